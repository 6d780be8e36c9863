# Benchmarks print figures and never assert speed. Every subfolder with a CMakeLists.txt is one benchmark.
file(GLOB _benches LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(b ${_benches})
  if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${b} AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${b}/CMakeLists.txt)
    add_subdirectory(${b})
  endif()
endforeach()
