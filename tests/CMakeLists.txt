find_package(Catch2 2 REQUIRED)
include(Catch)

# Shared test helpers (image comparison, statistics, server fixture).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/support/CMakeLists.txt)
  add_subdirectory(support)
endif()

# One folder per area, each with its own CMakeLists.txt adding one Catch2 executable.
file(GLOB _areas LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(area ${_areas})
  if(NOT area STREQUAL "support" AND NOT area STREQUAL "bench" AND NOT area STREQUAL "data"
     AND IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${area}
     AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
# Test code is compiled at -O1 in optimised builds: the renderer, server and client libraries the tests
# call keep the build type's flags (-O3 in Release), and the benchmarks keep them too. Test files are most
# of the build (Catch2's assertion expansions): -O1 takes a third off their compile time (api_test.cpp
# 20.2 -> 12.9 CPU-seconds, redis_queue_test.cpp 27.6 -> 17.5) and runs no test measurably slower.
if(CMAKE_BUILD_TYPE MATCHES "^(Release|RelWithDebInfo)$")
  foreach(area support ${_areas})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt AND NOT area STREQUAL "bench")
      get_property(_targets DIRECTORY ${area} PROPERTY BUILDSYSTEM_TARGETS)
      foreach(t ${_targets})
        get_target_property(_type ${t} TYPE)
        if(_type STREQUAL "EXECUTABLE" OR _type STREQUAL "STATIC_LIBRARY")
          target_compile_options(${t} PRIVATE -O1)
        endif()
      endforeach()
    endif()
  endforeach()
endif()
if(LUCENT_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
