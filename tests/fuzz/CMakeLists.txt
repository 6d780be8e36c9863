# libFuzzer targets, only with -DLUCENT_FUZZ=ON and clang; the normal (gcc) build ignores this folder.
#   cmake -S . -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang -DLUCENT_FUZZ=ON \
#         -DLUCENT_SANITIZE=ON -DLUCENT_BENCH=OFF
#   cmake --build build-fuzz --target scene_fuzzer
#   build-fuzz/bin/scene_fuzzer -max_total_time=600 -max_len=65536 tests/fuzz/corpus/scene
if(NOT LUCENT_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(WARNING "LUCENT_FUZZ needs clang; the fuzz targets are skipped")
  return()
endif()

# Coverage instrumentation for the code under test, so libFuzzer can see into the parser.
foreach(lib lucent_scene lucent_geometry)
  if(TARGET ${lib})
    target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
endforeach()

add_executable(scene_fuzzer scene_fuzzer.cpp)
target_link_libraries(scene_fuzzer PRIVATE renderer::scene)
target_compile_options(scene_fuzzer PRIVATE -fsanitize=fuzzer)
target_link_options(scene_fuzzer PRIVATE -fsanitize=fuzzer)

# OBJ + MTL import (input: OBJ text, optionally followed by "\n#MTL\n" and the material library).
#   build-fuzz/bin/obj_fuzzer -max_total_time=600 tests/fuzz/corpus/obj
add_executable(obj_fuzzer obj_fuzzer.cpp)
target_link_libraries(obj_fuzzer PRIVATE renderer::geometry)
target_compile_options(obj_fuzzer PRIVATE -fsanitize=fuzzer)
target_link_options(obj_fuzzer PRIVATE -fsanitize=fuzzer)

# glTF / GLB import (input: the model file; it may reference buffer.bin and image.png, GltfFuzzFolder.h).
#   build-fuzz/bin/gltf_fuzzer -max_total_time=600 tests/fuzz/corpus/gltf
add_executable(gltf_fuzzer gltf_fuzzer.cpp)
target_link_libraries(gltf_fuzzer PRIVATE renderer::geometry)
target_compile_options(gltf_fuzzer PRIVATE -fsanitize=fuzzer)
target_link_options(gltf_fuzzer PRIVATE -fsanitize=fuzzer)
