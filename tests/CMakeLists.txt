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
if(LUCENT_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
