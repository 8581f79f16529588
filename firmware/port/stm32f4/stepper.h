/* Step/direction outputs for the five motors, and (on the emulated board) the
 * motor plant they drive.
 *
 * The core commands each motor's raw position once per 1 ms tick, at most
 * motor_speed/1000 + 1 steps away. stepper_command() sets DIR and plans the
 * pulses; TIM5's update interrupt then emits them spread over the coming
 * millisecond: one slot per step of the motor with the most to go (+1),
 * each slot ending the previous slot's STEP pulses (so a pulse lasts one slot,
 * >= 10 us) and starting those of the motors a Bresenham accumulator puts
 * there. With nothing pending TIM5 stops, so an
 * idle node takes no step interrupts.
 *
 * Position feedback: on the emulated board a plant counts the pulses that
 * reach each motor (none while it is stalled; `push` displaces it, as a
 * knock would) and stands for an encoder: the generator steps until the
 * plant is where it was commanded, so lost steps are made up. Its home
 * switch is closed at raw position <= 0, where the motors power up. On a real
 * board without encoders the position is the pulse count (open loop) and the
 * home switches are read from GPIOC. stepper_busy(): the generator has not
 * yet had the slots the last command needs (main.c waits for them). */
#ifndef LN_STM32F4_STEPPER_H
#define LN_STM32F4_STEPPER_H

#include <stdbool.h>
#include <stdint.h>

#define STEPPER_MOTORS 5u

void stepper_init(void);
void stepper_command(uint8_t motor, int32_t raw);
int32_t stepper_position(uint8_t motor);
bool stepper_home(uint8_t motor);
bool stepper_busy(void);

/* Emulated plant only (fault injection for tests). */
void stepper_set_stalled(uint8_t motor, bool stalled);
void stepper_push(uint8_t motor, int32_t steps);

#endif
