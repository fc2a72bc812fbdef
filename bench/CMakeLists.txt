# One Google Benchmark program per file: bench/<room>_<what>_bench.cpp links depaint_<room>.
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src IN LISTS bench_sources)
  get_filename_component(name ${src} NAME_WE)
  string(REGEX MATCH "^[a-z]+" room ${name})
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE depaint_${room} benchmark::benchmark_main)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endforeach()
