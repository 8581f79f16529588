# The lamp node on an STM32F405, built with arm-none-eabi-gcc:
#   cmake -S firmware/port/stm32f4 -B firmware/build-mcu \
#         -DCMAKE_TOOLCHAIN_FILE=firmware/port/stm32f4/arm-none-eabi.cmake
# (scripts/mcu-build does this). Two images from the same drivers:
#   lampnode.elf        the emulated board (QEMU netduinoplus2), see board.h
#   lampnode-board.elf  a real STM32F405 board
cmake_minimum_required(VERSION 3.20)
project(lampnode_mcu C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE MinSizeRel CACHE STRING "Build type" FORCE)
endif()

set(LN_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../..)
set(LN_WARNINGS -Wall -Wextra -Wpedantic -Werror -Wshadow -Wconversion -Wcast-qual
    -Wstrict-prototypes -Wmissing-prototypes -Wundef -Wdouble-promotion)

# The portable core, unchanged: every .c of firmware/src.
file(GLOB LN_CORE_SOURCES CONFIGURE_DEPENDS ${LN_ROOT}/src/*.c)
add_library(lampnode_core_mcu STATIC ${LN_CORE_SOURCES})
target_include_directories(lampnode_core_mcu PUBLIC ${LN_ROOT}/include)
# No floating point in the core: with -mgeneral-regs-only any FP instruction fails.
target_compile_options(lampnode_core_mcu PRIVATE ${LN_WARNINGS} -Wfloat-equal
                       -mgeneral-regs-only -fstack-usage)

set(LN_PORT_SOURCES startup.c main.c commands.c clock.c rs485.c stepper.c pwm.c
    console.c iwdg.c)

function(ln_image name board_def nv_source)
  add_executable(${name} ${LN_PORT_SOURCES} ${nv_source} ${ARGN})
  set_target_properties(${name} PROPERTIES SUFFIX ".elf")
  target_compile_options(${name} PRIVATE ${LN_WARNINGS} -fstack-usage)
  if(board_def)
    target_compile_definitions(${name} PRIVATE ${board_def})
  endif()
  target_link_libraries(${name} PRIVATE lampnode_core_mcu)
  target_link_options(${name} PRIVATE -T${CMAKE_CURRENT_SOURCE_DIR}/stm32f405.ld
                      -Wl,-Map=${name}.map -Wl,--print-memory-usage)
  set_target_properties(${name} PROPERTIES LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/stm32f405.ld)
  add_custom_command(TARGET ${name} POST_BUILD
    COMMAND ${CMAKE_OBJCOPY} -O binary $<TARGET_FILE:${name}> ${name}.bin
    BYPRODUCTS ${name}.bin)
endfunction()

ln_image(lampnode LN_BOARD_QEMU nvstore_semihost.c semihost.c)
ln_image(lampnode-board "" nvstore_flash.c)
