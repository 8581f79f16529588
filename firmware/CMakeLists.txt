cmake_minimum_required(VERSION 3.20)
project(lampnode C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Debug CACHE STRING "Build type" FORCE)
endif()

# Sanitizers are on in the test (Debug) build.
if(CMAKE_BUILD_TYPE STREQUAL "Debug")
  set(LN_SANITIZE_DEFAULT ON)
else()
  set(LN_SANITIZE_DEFAULT OFF)
endif()
option(LN_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" ${LN_SANITIZE_DEFAULT})
set(LN_FUZZ_SECONDS 10 CACHE STRING "Seconds the ctest fuzz run lasts")

set(LN_WARNINGS -Wall -Wextra -Wpedantic -Werror -Wshadow -Wconversion -Wcast-qual
    -Wstrict-prototypes -Wmissing-prototypes -Wundef -Wdouble-promotion)

include(CheckCSourceCompiles)
set(LN_TRIVIAL_MAIN "int main(void) { return 0; }")

# Do the sanitizer runtimes link? (Debian's clang needs libclang-rt-14-dev for them;
# gcc's come with libasan/libubsan.) The fuzz target needs them in every build type.
set(CMAKE_REQUIRED_FLAGS -fsanitize=address,undefined)
set(CMAKE_REQUIRED_LINK_OPTIONS -fsanitize=address,undefined)
check_c_source_compiles("${LN_TRIVIAL_MAIN}" LN_HAVE_ASAN_UBSAN)
unset(CMAKE_REQUIRED_FLAGS)
unset(CMAKE_REQUIRED_LINK_OPTIONS)
set(LN_SAN_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)

if(LN_SANITIZE)
  # Fail early and clearly where the sanitizer runtimes are missing.
  if(NOT LN_HAVE_ASAN_UBSAN)
    message(FATAL_ERROR "ASan/UBSan do not link with ${CMAKE_C_COMPILER}: install the "
      "sanitizer runtimes (Debian clang: libclang-rt-14-dev), use gcc, or configure with "
      "-DLN_SANITIZE=OFF")
  endif()
  add_compile_options(${LN_SAN_FLAGS})
  add_link_options(-fsanitize=address,undefined)
endif()

# --- portable core: no hardware, no malloc, no floating point -------------
set(LN_CORE_SOURCES
  src/crc16.c
  src/error.c
  src/modbus_rtu.c
  src/modbus_pdu.c
  src/regmap.c
  src/motion.c
  src/dimmer.c
  src/watchdog.c
  src/eeprom.c
  src/node.c
)
add_library(lampnode_core STATIC ${LN_CORE_SOURCES})
target_include_directories(lampnode_core PUBLIC include)
# The core must not need floating point (an MCU's ISR path has none).
target_compile_options(lampnode_core PRIVATE ${LN_WARNINGS} -Wfloat-equal)

# The core compiled once more with the FPU/SIMD registers forbidden: any floating
# point that creeps into it breaks the build (the MCU's ISR path has none).
include(CheckCCompilerFlag)
check_c_compiler_flag(-mgeneral-regs-only LN_HAVE_GENERAL_REGS_ONLY)
if(LN_HAVE_GENERAL_REGS_ONLY)
  add_library(lampnode_core_nofloat OBJECT ${LN_CORE_SOURCES})
  target_include_directories(lampnode_core_nofloat PRIVATE include)
  target_compile_options(lampnode_core_nofloat PRIVATE ${LN_WARNINGS} -mgeneral-regs-only)
endif()

# --- host port: the pseudo-terminal simulator --------------------------------
add_executable(lampnode-sim port/host/main.c port/host/host_platform.c port/host/control.c
  port/host/eeprom_file.c)
target_compile_options(lampnode-sim PRIVATE ${LN_WARNINGS})
target_compile_definitions(lampnode-sim PRIVATE _XOPEN_SOURCE=700 _DEFAULT_SOURCE)
target_link_libraries(lampnode-sim PRIVATE lampnode_core)

# --- register-map dump (checked against rig/registers.json) ------------------
add_executable(regmap-dump tools/regmap_dump.c)
target_compile_options(regmap-dump PRIVATE ${LN_WARNINGS})
target_link_libraries(regmap-dump PRIVATE lampnode_core)

# --- tests -----------------------------------------------------------------------
enable_testing()
find_package(Python3 COMPONENTS Interpreter REQUIRED)

add_library(ln_test_support STATIC tests/fake_platform.c tests/test_util.c)
target_include_directories(ln_test_support PUBLIC tests)
target_compile_options(ln_test_support PRIVATE ${LN_WARNINGS})
target_link_libraries(ln_test_support PUBLIC lampnode_core)

foreach(t crc16 rtu_framing function_codes motion dimmer watchdog eeprom node)
  add_executable(test_${t} tests/test_${t}.c)
  target_compile_options(test_${t} PRIVATE ${LN_WARNINGS})
  target_link_libraries(test_${t} PRIVATE ln_test_support)
  add_test(NAME ${t} COMMAND test_${t})
  set_tests_properties(${t} PROPERTIES TIMEOUT 60)
endforeach()

# The harness fails an executable that ran no check, and a test function that made none:
foreach(t no_checks empty_test_function)
  add_executable(test_harness_${t} tests/test_harness_self.c)
  target_compile_options(test_harness_${t} PRIVATE ${LN_WARNINGS})
  target_link_libraries(test_harness_${t} PRIVATE ln_test_support)
  # exits non-zero, and says why (a crash would not)
  add_test(NAME harness_fails_on_${t}
    COMMAND sh -c "! \"$0\" && \"$0\" | grep -q 'ran no check'" $<TARGET_FILE:test_harness_${t}>)
endforeach()
target_compile_definitions(test_harness_empty_test_function PRIVATE LN_SELFTEST_RUN_EMPTY)

add_test(NAME regmap_matches_json
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_regmap.py
          ${CMAKE_CURRENT_SOURCE_DIR}/../rig/registers.json $<TARGET_FILE:regmap-dump>)
add_test(NAME regmap_check_detects_difference
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_regmap.py --self-test
          ${CMAKE_CURRENT_SOURCE_DIR}/../rig/registers.json $<TARGET_FILE:regmap-dump>)

# --- fuzz target: libFuzzer with clang, a bounded mutation driver otherwise ---------
# Always under ASan+UBSan, whatever the build type (a fuzz run without them finds
# little), so it is left out where their runtimes do not link. The core is built once
# more for it, at -O1 (speed is coverage in a time-bounded run), with libFuzzer's
# coverage hooks under clang.
set(LN_HAVE_LIBFUZZER OFF)
if(LN_HAVE_ASAN_UBSAN AND CMAKE_C_COMPILER_ID MATCHES "Clang")
  set(CMAKE_REQUIRED_FLAGS -fsanitize=fuzzer)
  set(CMAKE_REQUIRED_LINK_OPTIONS -fsanitize=fuzzer)
  check_c_source_compiles(
    "#include <stddef.h>\n#include <stdint.h>\nint LLVMFuzzerTestOneInput(const uint8_t *d, size_t n);\nint LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { (void)d; (void)n; return 0; }"
    LN_LIBFUZZER_LINKS)
  unset(CMAKE_REQUIRED_FLAGS)
  unset(CMAKE_REQUIRED_LINK_OPTIONS)
  set(LN_HAVE_LIBFUZZER ${LN_LIBFUZZER_LINKS})
endif()
if(NOT LN_HAVE_ASAN_UBSAN)
  message(STATUS "fuzz_rtu: left out, ASan/UBSan do not link with ${CMAKE_C_COMPILER}")
else()
  add_library(lampnode_core_fuzz STATIC ${LN_CORE_SOURCES})
  target_include_directories(lampnode_core_fuzz PUBLIC include)
  target_compile_options(lampnode_core_fuzz PRIVATE ${LN_WARNINGS} ${LN_SAN_FLAGS} -O1)
  if(LN_HAVE_LIBFUZZER)
    message(STATUS "fuzz_rtu: libFuzzer")
    target_compile_options(lampnode_core_fuzz PRIVATE -fsanitize=fuzzer-no-link)
    # The motion profile's 64-bit arithmetic (an integer square root per motor per tick)
    # took most of the run time under comparison tracing, which helps with the parser's
    # constants, not with it: edge coverage only there (a source property, so it holds
    # for motion.c in every target of a clang build; only this one has coverage).
    set_source_files_properties(src/motion.c TARGET_DIRECTORY lampnode_core_fuzz
      PROPERTIES COMPILE_OPTIONS -fno-sanitize-coverage=trace-cmp)
    add_executable(fuzz_rtu fuzz/fuzz_rtu.c tests/fake_platform.c)
    target_compile_options(fuzz_rtu PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_rtu PRIVATE -fsanitize=fuzzer)
    # New inputs go to the first (build-tree) corpus; the committed seeds are read only.
    file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fuzz-corpus)
    set(LN_FUZZ_ARGS -max_total_time=${LN_FUZZ_SECONDS} -seed=1
        -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/
        ${CMAKE_CURRENT_BINARY_DIR}/fuzz-corpus ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus)
  else()
    message(STATUS "fuzz_rtu: stand-alone mutation driver (no libFuzzer with this compiler)")
    add_executable(fuzz_rtu fuzz/fuzz_rtu.c fuzz/standalone_driver.c tests/fake_platform.c)
    set(LN_FUZZ_ARGS --seconds ${LN_FUZZ_SECONDS} --seed 1
        --corpus ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus)
    set_source_files_properties(fuzz/standalone_driver.c PROPERTIES
      COMPILE_DEFINITIONS _POSIX_C_SOURCE=200809L)
  endif()
  target_include_directories(fuzz_rtu PRIVATE tests)
  target_compile_options(fuzz_rtu PRIVATE ${LN_WARNINGS} ${LN_SAN_FLAGS} -O1)
  target_link_options(fuzz_rtu PRIVATE -fsanitize=address,undefined)
  target_link_libraries(fuzz_rtu PRIVATE lampnode_core_fuzz)
  add_test(NAME fuzz_rtu_bounded COMMAND fuzz_rtu ${LN_FUZZ_ARGS})
  set_tests_properties(fuzz_rtu_bounded PROPERTIES TIMEOUT 90)
endif()
