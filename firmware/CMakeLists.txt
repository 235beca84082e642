# packscan trigger firmware.  One source tree, three kinds of build:
#   host (default):  core library, posix board program, cmocka unit tests
#                    (-DTRG_SANITIZE=ON for ASan/UBSan), libFuzzer target
#                    (-DTRG_FUZZ=ON with clang): the trigger frame parser and
#                    the projector bridge
#   stm32f4:         -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi.cmake
cmake_minimum_required(VERSION 3.20)
project(packscan_trigger C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)

option(TRG_SANITIZE "Build host code with ASan and UBSan" OFF)
option(TRG_FUZZ "Build the libFuzzer frame-parser target (clang)" OFF)
option(TRG_TESTS "Build the cmocka unit tests" ON)

# Build id: the first 8 hex digits of the git commit, 0 outside a checkout.
execute_process(COMMAND git rev-parse --short=8 HEAD
                WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                OUTPUT_VARIABLE TRG_GIT_HASH OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET RESULT_VARIABLE TRG_GIT_RC)
if(TRG_GIT_RC EQUAL 0 AND TRG_GIT_HASH MATCHES "^[0-9a-f]+$")
  set(TRG_BUILD_ID "0x${TRG_GIT_HASH}u")
else()
  set(TRG_BUILD_ID "0u")
endif()

set(TRG_WARNINGS -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes -Wconversion
    -Wno-sign-conversion)

add_library(trg_core STATIC
  core/src/app.c
  core/src/brg_bridge.c
  core/src/brg_dlpc350.c
  core/src/brg_i2c.c
  core/src/brg_link.c
  core/src/cobs.c
  core/src/crc16.c
  core/src/debounce.c
  core/src/event_queue.c
  core/src/protocol.c
  core/src/sequencer.c)
target_include_directories(trg_core PUBLIC core/include)
target_compile_options(trg_core PRIVATE ${TRG_WARNINGS})
target_compile_definitions(trg_core PUBLIC TRG_BUILD_ID=${TRG_BUILD_ID})

if(CMAKE_CROSSCOMPILING)
  add_subdirectory(board/stm32f4)
  return()
endif()

if(TRG_SANITIZE)
  set(TRG_SAN_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all
      -fno-omit-frame-pointer)
  target_compile_options(trg_core PUBLIC ${TRG_SAN_FLAGS})
  target_link_options(trg_core PUBLIC ${TRG_SAN_FLAGS})
endif()

# The simulated DLPC350 and I2C bus behind the posix board's bridge (also used
# by the host tests and the bridge fuzzer).
add_library(trg_posix_sim STATIC board/posix/sim_dlpc350.c board/posix/sim_i2c.c)
target_include_directories(trg_posix_sim PUBLIC board/posix)
target_link_libraries(trg_posix_sim PUBLIC trg_core)
target_compile_options(trg_posix_sim PRIVATE ${TRG_WARNINGS})

add_executable(packscan-trigger-posix board/posix/main.c board/posix/bridge_posix.c)
target_link_libraries(packscan-trigger-posix PRIVATE trg_posix_sim)
target_compile_options(packscan-trigger-posix PRIVATE ${TRG_WARNINGS})

if(TRG_FUZZ)
  add_executable(fuzz_frame_parser fuzz/fuzz_frame_parser.c)
  target_link_libraries(fuzz_frame_parser PRIVATE trg_core)
  target_compile_options(trg_core PUBLIC -fsanitize=fuzzer-no-link,address,undefined)
  target_compile_options(fuzz_frame_parser PRIVATE ${TRG_WARNINGS} -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_frame_parser PRIVATE -fsanitize=fuzzer,address,undefined)
  add_executable(fuzz_projector_link fuzz/fuzz_projector_link.c)
  target_link_libraries(fuzz_projector_link PRIVATE trg_posix_sim)
  target_compile_options(fuzz_projector_link PRIVATE ${TRG_WARNINGS} -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_projector_link PRIVATE -fsanitize=fuzzer,address,undefined)
endif()

if(TRG_TESTS)
  enable_testing()
  add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../tests/firmware ${CMAKE_BINARY_DIR}/tests)
endif()
