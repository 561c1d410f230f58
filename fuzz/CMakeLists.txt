# libFuzzer targets (clang only): `make fuzz`, or configure with CXX=clang++ and
# -DMUSEL_BUILD_FUZZ=ON. How to run them, and what the runs found: README.md.
# Adding a target is one line at the end: musel_add_fuzzer(<name> <source>).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "MUSEL_BUILD_FUZZ=ON needs clang for libFuzzer: CXX=clang++ cmake ...")
endif()

set(MUSEL_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=undefined
                          -fno-omit-frame-pointer)
# The library is instrumented for coverage and the sanitizers, without libFuzzer's main().
target_compile_options(musel PRIVATE -fsanitize=fuzzer-no-link ${MUSEL_FUZZ_SANITIZERS})
if(TARGET musel_robot)
  target_compile_options(musel_robot PRIVATE -fsanitize=fuzzer-no-link ${MUSEL_FUZZ_SANITIZERS})
endif()

function(musel_add_fuzzer name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE musel::musel nlohmann_json::nlohmann_json)
  target_compile_definitions(${name} PRIVATE MUSEL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${MUSEL_FUZZ_SANITIZERS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer ${MUSEL_FUZZ_SANITIZERS})
endfunction()

musel_add_fuzzer(fuzz_gen fuzz_gen.cpp)
musel_add_fuzzer(fuzz_yaml fuzz_yaml.cpp)
musel_add_fuzzer(fuzz_csv fuzz_csv.cpp)
musel_add_fuzzer(fuzz_auth fuzz_auth.cpp)
if(TARGET musel_robot)
  musel_add_fuzzer(fuzz_arena fuzz_arena.cpp)
  target_link_libraries(fuzz_arena PRIVATE musel::robot)
endif()
musel_add_fuzzer(fuzz_protocol fuzz_protocol.cpp)
musel_add_fuzzer(fuzz_journal fuzz_journal.cpp)
musel_add_fuzzer(fuzz_binary_plant fuzz_binary_plant.cpp)
target_link_libraries(fuzz_binary_plant PRIVATE ZLIB::ZLIB)
