# libFuzzer harnesses for the readers (configure with CXX=clang++ and
# -DKEYSMITH_FUZZ=ON; scripts/fuzz.sh runs them). Each takes the fuzzer's
# bytes as a file of its format and reads it as keysmith does; a crash,
# leak, sanitizer report or hang is a finding, an InputError is not.
foreach(harness gltf obj text)
  add_executable(fuzz_${harness} fuzz_${harness}.cpp)
  target_link_libraries(fuzz_${harness} PRIVATE keysmith_core)
  target_link_options(fuzz_${harness} PRIVATE -fsanitize=fuzzer)
endforeach()
