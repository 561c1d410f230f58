# Google Benchmark programs, built only with -DMUSEL_BUILD_BENCH=ON (`make bench`); results
# are recorded in bench/README.md. Add a program with one line: musel_add_bench(<name> <src>).
find_package(benchmark REQUIRED)

function(musel_add_bench name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE musel::musel benchmark::benchmark fmt::fmt)
  target_compile_options(${name} PRIVATE ${MUSEL_WARNINGS})
endfunction()

musel_add_bench(bench_compose bench_compose.cpp)
musel_add_bench(bench_measure bench_measure.cpp)
target_link_libraries(bench_measure PRIVATE Eigen3::Eigen)
musel_add_bench(bench_synth bench_synth.cpp)
musel_add_bench(bench_journal bench_journal.cpp)
musel_add_bench(bench_adapt bench_adapt.cpp)
# 16 robots' round trips while a 10^6-state supervisor loads (the measurement of
# tests/support/fleet_load.hpp, which tests/test_dcm_fleet_load.cpp checks with a margin).
musel_add_bench(bench_dcm_load bench_dcm_load.cpp)
target_include_directories(bench_dcm_load PRIVATE ${PROJECT_SOURCE_DIR}/tests)
if(TARGET musel_robot)
  musel_add_bench(bench_testbed bench_testbed.cpp)
  # The TLS certificates are made with tests/support/tls_certs.hpp (OpenSSL's C API).
  target_include_directories(bench_testbed PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(bench_testbed PRIVATE musel::robot OpenSSL::SSL OpenSSL::Crypto)
endif()
musel_add_bench(bench_binary_plant bench_binary_plant.cpp)
# The model readers and writers (issue 15, item 2), against the yaml-cpp reader they replaced.
musel_add_bench(bench_io bench_io.cpp ${PROJECT_SOURCE_DIR}/tests/support/model_yaml_cpp.cpp)
target_include_directories(bench_io PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(bench_io PRIVATE yaml-cpp)
# This machine's memory bandwidth (copy, scale, add, triad on 1 and 2 threads): the limit the
# solver and composition figures are compared with.
musel_add_bench(bench_stream bench_stream.cpp)
find_package(Threads REQUIRED)
target_link_libraries(bench_stream PRIVATE Threads::Threads)
# 50 robots' round trips without and with the live view and 10 open pages, and 100 streams for
# a minute (bench/README.md, "live view").
musel_add_bench(bench_http_view bench_http_view.cpp)
target_link_libraries(bench_http_view PRIVATE PkgConfig::HTTPLIB nlohmann_json::nlohmann_json)
target_compile_definitions(bench_http_view PRIVATE MUSEL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The PETSc engines under mpirun (MUSEL_WITH_PETSC; bench/README.md, "PETSc engine").
if(TARGET musel_distributed)
  add_executable(bench_petsc bench_petsc.cpp)
  target_link_libraries(bench_petsc PRIVATE musel::distributed musel::musel MPI::MPI_CXX fmt::fmt)
  target_compile_options(bench_petsc PRIVATE ${MUSEL_WARNINGS})
endif()
# Robots and pages against a running musel serve --http, in a process of their own (the
# server's RSS without the clients'; bench/README.md, "live view"). Not a Google Benchmark.
add_executable(http_view_clients http_view_clients.cpp)
target_link_libraries(http_view_clients PRIVATE musel::musel PkgConfig::HTTPLIB)
target_compile_options(http_view_clients PRIVATE ${MUSEL_WARNINGS})
target_compile_definitions(http_view_clients PRIVATE MUSEL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
