# One static library per room; dependencies point one way:
# cli -> {run, viz, exp} -> io -> algo -> comm -> {env, nn, graph}; every room -> util.
# util: random streams and byte serialisation (header-only), and the build's identity
# (version, git commit, build type), regenerated at every build.
set(DEPAINT_BUILD_INFO_CPP ${CMAKE_BINARY_DIR}/generated/build_info.cpp)
add_custom_target(depaint_build_info_gen
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${DEPAINT_BUILD_INFO_CPP}
          -DVERSION=${PROJECT_VERSION} -DBUILD_TYPE=${CMAKE_BUILD_TYPE} -P ${PROJECT_SOURCE_DIR}/cmake/build_info.cmake
  BYPRODUCTS ${DEPAINT_BUILD_INFO_CPP}
  COMMENT "build info (version, git commit)")
add_library(depaint_util STATIC ${DEPAINT_BUILD_INFO_CPP})
add_dependencies(depaint_util depaint_build_info_gen)
target_include_directories(depaint_util PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
add_library(depaint_env STATIC
  env/particle_world.cpp env/particle_scenario.cpp env/cooperative_navigation.cpp env/predator_prey.cpp env/multi_goal.cpp env/registry.cpp env/episodes.cpp)
target_include_directories(depaint_env PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(depaint_env PUBLIC depaint_util Eigen3::Eigen)

add_library(depaint_graph STATIC graph/topology.cpp graph/mixing.cpp)
target_include_directories(depaint_graph PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(depaint_graph PUBLIC Eigen3::Eigen)

add_library(depaint_nn STATIC nn/mlp.cpp nn/stepwise_forward.cpp nn/adam.cpp nn/categorical.cpp nn/mixer.cpp nn/rmsprop.cpp)
target_include_directories(depaint_nn PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(depaint_nn PUBLIC depaint_util Eigen3::Eigen)

add_library(depaint_comm STATIC comm/communicator.cpp comm/in_process.cpp comm/link_model.cpp)
target_include_directories(depaint_comm PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(depaint_comm PUBLIC depaint_graph Threads::Threads)

add_library(depaint_algo STATIC algo/depaint.cpp algo/depaint_checkpoint.cpp algo/depaint_diagnostics.cpp algo/depaint_natural.cpp algo/natural_gradient.cpp algo/advantages.cpp algo/rollout.cpp algo/figures.cpp
  algo/cmix.cpp algo/learners.cpp algo/spec_helpers.cpp algo/depaint_learner.cpp algo/cmix_learner.cpp algo/safe_dec_pg.cpp algo/safe_dec_pg_learner.cpp algo/team_policy.cpp algo/work_pool.cpp
  algo/controllers.cpp algo/ppo_lagrangian.cpp algo/ppo_lagrangian_learner.cpp algo/mappo_lagrangian_learner.cpp
  algo/ippo_lagrangian_learner.cpp)
target_include_directories(depaint_algo PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(depaint_algo PUBLIC depaint_env depaint_nn depaint_graph depaint_comm Threads::Threads)

add_library(depaint_io STATIC io/config.cpp io/metrics.cpp io/policy_file.cpp io/atomic_file.cpp io/plot.cpp
  io/gnuplot.cpp io/footprint.cpp io/safe_files.cpp io/config_checks.cpp)
target_include_directories(depaint_io PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(depaint_io PUBLIC depaint_util depaint_algo tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)

# Rollout recording and Cairo pictures of them (depaint rollout / render).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
add_library(depaint_viz STATIC viz/rollout.cpp viz/rollout_file.cpp viz/render.cpp viz/encode.cpp viz/render_limits.cpp)
target_include_directories(depaint_viz PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
# zlib: PNG chunk checksums (crc32); giflib: animated GIFs.
find_package(ZLIB REQUIRED)
find_package(GIF REQUIRED)
target_link_libraries(depaint_viz PUBLIC depaint_io PkgConfig::CAIRO PRIVATE ZLIB::ZLIB GIF::GIF)

# viz reaches neither graph/ nor comm/ (docs/architecture.md): a saved team's start
# comes from its learner's spec, so no viz file includes them. Checked when configuring.
file(GLOB depaint_viz_files ${CMAKE_CURRENT_SOURCE_DIR}/viz/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/viz/*.hpp)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${depaint_viz_files})
foreach(f IN LISTS depaint_viz_files)
  file(STRINGS ${f} depaint_bad_includes REGEX "#include \"(graph|comm)/")
  if(depaint_bad_includes)
    message(FATAL_ERROR "${f}: viz must not include graph/ or comm/ (${depaint_bad_includes})")
  endif()
endforeach()

# Experiment sweeps and reports (depaint sweep / report).
add_library(depaint_exp STATIC exp/sweep.cpp exp/statistics.cpp exp/report.cpp)
target_include_directories(depaint_exp PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
# Boost.Math (header-only): the Student-t quantile of the report's intervals.
find_package(Boost REQUIRED)
target_link_libraries(depaint_exp PUBLIC depaint_io PRIVATE Boost::headers)

# The training run as a library (run/trainer.hpp): the CLI and the Python package call it.
add_library(depaint_run STATIC run/trainer.cpp run/checkpoint.cpp run/process_mpi.cpp run/previous_run.cpp)
target_include_directories(depaint_run PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(depaint_run PUBLIC depaint_io)
# MPI backend (optional): its own library, so only the trainer links MPI.
if(MPI_FOUND)
  add_library(depaint_comm_mpi STATIC comm/mpi.cpp comm/mpi_sync.cpp comm/mpi_async.cpp)
  target_include_directories(depaint_comm_mpi PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
  target_link_libraries(depaint_comm_mpi PUBLIC depaint_comm MPI::MPI_CXX)
  target_link_libraries(depaint_run PUBLIC depaint_comm_mpi)
  target_compile_definitions(depaint_run PRIVATE DEPAINT_HAVE_MPI)
endif()

add_executable(depaint cli/main.cpp cli/train.cpp cli/eval.cpp cli/progress.cpp cli/rollout.cpp cli/sweep.cpp)
target_link_libraries(depaint PRIVATE depaint_run depaint_viz depaint_exp CLI11::CLI11)
set_target_properties(depaint PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

# Installing: the CLI, the room libraries, their headers (include/depaint/<room>/*.hpp),
# an exported package (find_package(depaint) -> depaint::depaint) and depaint.pc.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
add_library(depaint_library INTERFACE)  # every room: what depaint::depaint links
target_link_libraries(depaint_library INTERFACE depaint_run depaint_viz depaint_exp)
target_compile_definitions(depaint_library INTERFACE EIGEN_DONT_PARALLELIZE)
set_target_properties(depaint_library PROPERTIES EXPORT_NAME depaint)
set(depaint_rooms depaint_util depaint_env depaint_graph depaint_nn depaint_comm depaint_algo depaint_io
    depaint_viz depaint_exp depaint_run)
if(MPI_FOUND)
  list(APPEND depaint_rooms depaint_comm_mpi)
endif()
install(TARGETS depaint RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS ${depaint_rooms} depaint_library EXPORT depaintTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/depaint)
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/depaint
        FILES_MATCHING PATTERN "*.hpp" PATTERN "cli" EXCLUDE)
set(depaint_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/depaint)
install(EXPORT depaintTargets NAMESPACE depaint:: DESTINATION ${depaint_cmake_dir})
set(DEPAINT_WITH_MPI ${MPI_FOUND})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/depaintConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/depaintConfig.cmake INSTALL_DESTINATION ${depaint_cmake_dir})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/depaintConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/depaintConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/depaintConfigVersion.cmake
        DESTINATION ${depaint_cmake_dir})
# pkg-config: static libraries, users of a library first.
set(depaint_pc_libs "-ldepaint_run")
if(MPI_FOUND)
  string(APPEND depaint_pc_libs " -ldepaint_comm_mpi")
endif()
string(APPEND depaint_pc_libs " -ldepaint_viz -ldepaint_exp -ldepaint_io -ldepaint_algo -ldepaint_comm -ldepaint_nn -ldepaint_graph -ldepaint_env -ldepaint_util")
configure_file(${PROJECT_SOURCE_DIR}/cmake/depaint.pc.in ${CMAKE_CURRENT_BINARY_DIR}/depaint.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/depaint.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
