# One GoogleTest program per file: tests/<room>_<what>_test.cpp links depaint_<room>.
# (cli_* tests run the built `depaint` binary; its path arrives as DEPAINT_BIN.)
include(GoogleTest)
file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src IN LISTS test_sources)
  get_filename_component(name ${src} NAME_WE)
  string(REGEX MATCH "^[a-z]+" room ${name})
  add_executable(${name} ${src})
  if(room STREQUAL "cli")
    target_link_libraries(${name} PRIVATE depaint_io GTest::gtest_main)
    add_dependencies(${name} depaint)
  elseif(room STREQUAL "run")  # the trainer, viz to record and exp to sweep what it trained
    target_link_libraries(${name} PRIVATE depaint_run depaint_viz depaint_exp GTest::gtest_main)
  else()
    target_link_libraries(${name} PRIVATE depaint_${room} GTest::gtest_main)
  endif()
  target_compile_definitions(${name} PRIVATE
    DEPAINT_BIN="$<TARGET_FILE:depaint>"
    DEPAINT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(room STREQUAL "run" AND MPI_FOUND)
    target_compile_definitions(${name} PRIVATE DEPAINT_MPIEXEC="${MPIEXEC_EXECUTABLE}")
    add_dependencies(${name} depaint)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endforeach()
# The toy learner outside src/ (also built into the test-only Python module, python/CMakeLists.txt).
target_sources(run_registered_learner_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/random_search_learner.cpp)

# MPI backend: mpirun-driven end-to-end tests (tests/mpi), only when MPI was found.
if(MPI_FOUND)
  add_subdirectory(mpi)
endif()

# The installed tree serves a program outside it (find_package(depaint) and pkg-config).
add_test(NAME install_consumer
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_consumer -DLIBDIR=${CMAKE_INSTALL_LIBDIR}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/install/run_consumer.cmake)
set_tests_properties(install_consumer PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)

# The tree follows .clang-format (clang-format 14; skipped, and says so, without it).
add_test(NAME format_check COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/format/check_format.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(format_check PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
