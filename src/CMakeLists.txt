# One static library per room; dependencies point one way:
# cli -> {run, viz, exp} -> io -> algo -> comm -> {env, nn, graph}; every room -> util.
add_library(depaint_util INTERFACE)  # header-only: random streams, byte serialisation
target_include_directories(depaint_util INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
add_library(depaint_env STATIC
  env/particle_world.cpp env/cooperative_navigation.cpp env/predator_prey.cpp env/registry.cpp)
target_include_directories(depaint_env PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(depaint_env PUBLIC depaint_util Eigen3::Eigen)

add_library(depaint_graph STATIC graph/topology.cpp graph/mixing.cpp)
target_include_directories(depaint_graph PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(depaint_graph PUBLIC Eigen3::Eigen)

add_library(depaint_nn STATIC nn/mlp.cpp nn/adam.cpp nn/categorical.cpp nn/mixer.cpp nn/rmsprop.cpp)
target_include_directories(depaint_nn PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(depaint_nn PUBLIC depaint_util Eigen3::Eigen)

add_library(depaint_comm STATIC comm/communicator.cpp comm/in_process.cpp)
target_include_directories(depaint_comm PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(depaint_comm PUBLIC depaint_graph Threads::Threads)

add_library(depaint_algo STATIC algo/depaint.cpp algo/advantages.cpp algo/rollout.cpp algo/figures.cpp
  algo/cmix.cpp algo/learners.cpp)
target_include_directories(depaint_algo PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(depaint_algo PUBLIC depaint_env depaint_nn depaint_graph depaint_comm Threads::Threads)

add_library(depaint_io STATIC io/config.cpp io/metrics.cpp io/policy_file.cpp io/atomic_file.cpp io/plot.cpp
  io/footprint.cpp)
target_include_directories(depaint_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(depaint_io PUBLIC depaint_algo tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)

# Rollout recording and Cairo pictures of them (depaint rollout / render).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
add_library(depaint_viz STATIC viz/rollout.cpp viz/render.cpp)
target_include_directories(depaint_viz PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(depaint_viz PUBLIC depaint_io PkgConfig::CAIRO)

# Experiment sweeps and reports (depaint sweep / report).
add_library(depaint_exp STATIC exp/sweep.cpp exp/report.cpp)
target_include_directories(depaint_exp PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(depaint_exp PUBLIC depaint_io)

# The training run as a library (run/trainer.hpp): the CLI and the Python package call it.
add_library(depaint_run STATIC run/trainer.cpp run/checkpoint.cpp run/process_mpi.cpp)
target_include_directories(depaint_run PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(depaint_run PUBLIC depaint_io)
# MPI backend (optional): its own library, so only the trainer links MPI.
if(MPI_FOUND)
  add_library(depaint_comm_mpi STATIC comm/mpi.cpp)
  target_include_directories(depaint_comm_mpi PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(depaint_comm_mpi PUBLIC depaint_comm MPI::MPI_CXX)
  target_link_libraries(depaint_run PUBLIC depaint_comm_mpi)
  target_compile_definitions(depaint_run PRIVATE DEPAINT_HAVE_MPI)
endif()

add_executable(depaint cli/main.cpp cli/train.cpp cli/eval.cpp cli/progress.cpp cli/rollout.cpp cli/sweep.cpp)
target_link_libraries(depaint PRIVATE depaint_run depaint_viz depaint_exp CLI11::CLI11)
set_target_properties(depaint PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
