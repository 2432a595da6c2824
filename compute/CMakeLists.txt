# The CPU reference backend is always built: it is the test oracle.
keysmith_layer(keysmith_compute SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/cpu/*.cpp
               LINKS Eigen3::Eigen Threads::Threads)
# The version `keysmith --version` prints and every output and report records.
target_compile_definitions(keysmith_compute PUBLIC KEYSMITH_VERSION="${PROJECT_VERSION}")
# The fast backend's vector type crosses only inline functions of one file, so
# GCC's note that its ABI differs between the baseline and AVX2 clones is moot.
if(KEYSMITH_SANITIZE)
  # The sanitizer build keeps lavapipe loaded (tests/sanitizer_suppressions.txt says why).
  set_source_files_properties(vulkan/context.cpp PROPERTIES COMPILE_DEFINITIONS KEYSMITH_SANITIZE_BUILD=1)
endif()
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/cpu/cpu_backend.cpp PROPERTIES COMPILE_OPTIONS -Wno-psabi)

# The Vulkan backend runs the per-triangle kernels as compute shaders
# (docs/method.md, "Where the work runs"). With the option OFF a stub keeps the
# interface: make_vulkan_backend() throws DeviceError and vulkan_compiled_in()
# is false, so callers fall back to the CPU backend and the tests skip.
option(KEYSMITH_WITH_VULKAN "Build the Vulkan compute backend (needs libvulkan-dev and glslang-tools)" ON)
if(KEYSMITH_WITH_VULKAN)
  find_package(Vulkan)
  if(NOT Vulkan_FOUND)
    message(FATAL_ERROR "KEYSMITH_WITH_VULKAN is ON but the Vulkan headers and loader were not found: "
                        "install the Debian package libvulkan-dev (and mesa-vulkan-drivers for the lavapipe CPU "
                        "driver), or configure with -DKEYSMITH_WITH_VULKAN=OFF")
  endif()
  # FindVulkan also looks for glslangValidator, which compiles the shaders.
  if(NOT Vulkan_GLSLANG_VALIDATOR_EXECUTABLE)
    message(FATAL_ERROR "KEYSMITH_WITH_VULKAN is ON but glslangValidator was not found: install the Debian "
                        "package glslang-tools, or configure with -DKEYSMITH_WITH_VULKAN=OFF")
  endif()
  keysmith_embed_shaders(keysmith_compute ${Vulkan_GLSLANG_VALIDATOR_EXECUTABLE})
  file(GLOB KEYSMITH_VULKAN_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vulkan/*.cpp)
  list(REMOVE_ITEM KEYSMITH_VULKAN_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/vulkan/vulkan_stub.cpp)
  target_sources(keysmith_compute PRIVATE ${KEYSMITH_VULKAN_SOURCES})
  target_link_libraries(keysmith_compute PRIVATE Vulkan::Vulkan)
else()
  # The chunk planner is plain arithmetic; built here too, its tests run in
  # both configurations.
  target_sources(keysmith_compute PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/vulkan/vulkan_stub.cpp
                                       ${CMAKE_CURRENT_SOURCE_DIR}/vulkan/chunk_plan.cpp)
endif()
