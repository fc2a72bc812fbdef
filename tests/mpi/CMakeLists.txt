# MPI backend tests (only when MPI was found): each case runs mpirun from a script.
# Root in CI needs the allow-run-as-root variables; --oversubscribe lets 5 ranks share 2 cores.
foreach(case IN ITEMS "equal 3" "equal 5" "equal_own 3" equal_pursuit audit fault mismatch resume_in_process interrupt nonfinite
                      "equal_lossy 3" "equal_lossy 5" async async_kill async_typed recovery
                      "safe_dec_pg_equal 3" safe_dec_pg_audit)
  string(REPLACE " " "_" name "mpi_${case}")
  separate_arguments(case_args UNIX_COMMAND "${case}")
  add_test(NAME ${name}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/mpi_test.sh $<TARGET_FILE:depaint> ${MPIEXEC_EXECUTABLE} ${case_args})
  set_tests_properties(${name} PROPERTIES TIMEOUT 120 LABELS mpi
    ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1")
endforeach()

# Several hosts in network namespaces, Open MPI over TCP between them (tests/net/netns_test.sh):
# needs root and iproute2, else it skips (exit 77) saying why. RUN_SERIAL: it makes network devices.
# async_shaped: async over 10 Mbit/s with 100 ms delay and 10% loss (about 95 s here).
foreach(case IN ITEMS sync_equal async_shaped)
  add_test(NAME netns_${case}
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/net/netns_test.sh $<TARGET_FILE:depaint> ${MPIEXEC_EXECUTABLE} ${case})
  set_tests_properties(netns_${case} PROPERTIES TIMEOUT 600 LABELS "mpi;netns" SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
endforeach()
