// Retargets a character with the installed library:
//   consumer SOURCE.glb TARGET.glb OUT.glb
// prints the shape count and the version; exits with the error's exit code.
#include <cstdio>
#include <keysmith/keysmith.h>

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: consumer SOURCE.glb TARGET.glb OUT.glb\n");
    return 1;
  }
  try {
    const keysmith::Blendshapes source = keysmith::Blendshapes::load(argv[1]);
    const keysmith::Blendshapes target = keysmith::Blendshapes::load(argv[2]);
    const keysmith::Result result = keysmith::retarget(source, target);
    result.shapes.save(argv[3]);
    std::printf("keysmith %s: %d shapes, %d failed\n", keysmith::version(), result.shapes.shape_count(),
                result.failed_count());
    return result.failed_count() > 0 ? 4 : 0;
  } catch (const keysmith::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return e.exit_code();
  }
}
