file(GLOB DIFFTOP_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
add_executable(difftop_bench ${DIFFTOP_BENCH_SOURCES} bench_main.cc)
target_link_libraries(difftop_bench PRIVATE difftop::apps benchmark::benchmark)
set_target_properties(difftop_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
