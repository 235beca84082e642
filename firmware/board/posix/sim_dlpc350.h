/* A simulated DLPC350 as an I2C target: the posix board's projector behind the
 * bridge.  A port of daemon/packscan/devices/sim_projector.py's SimDLPC350 (the
 * same state, the same refusals, the same validation bits), reached through the
 * controller's I2C command form (brg/dlpc350.h) instead of USB packets.
 *
 * Each command ends with a status byte the master reads back: 0x01 done, 0x03
 * refused (the bridge turns that into a NACK reply), 0x00 not ready (only while
 * `busy_reads` is injected).  `flash` says what the technician stored: the bit
 * depth and number of patterns of each flash image (depth 0: no image). */
#ifndef SIM_DLPC350_H
#define SIM_DLPC350_H
#include <stdbool.h>
#include <stdint.h>

#include "brg/dlpc350.h"
#include "sim_i2c.h"

#define SIM_DLPC350_FLASH_IMAGES 256u
#define SIM_DLPC350_LUT_ENTRIES 128u
#define SIM_DLPC350_IMAGE_LUT 64u
#define SIM_DLPC350_REFUSALS 8u
#define SIM_DLPC350_REFUSAL_TEXT 80u
#define SIM_DLPC350_COMMAND_MAX 600u

struct sim_dlpc350_image {
    uint8_t bit_depth; /* 1..8, 0 = no image at this index */
    uint8_t slots;     /* patterns stored in it */
};

/* What one trigger pulse put on the DMD. */
struct sim_dlpc350_shown {
    uint8_t lut_index, image, number, bit_depth;
    bool invert;
};

struct sim_dlpc350 {
    struct sim_dlpc350_image flash[SIM_DLPC350_FLASH_IMAGES];
    /* controller state (sim_projector.py's names) */
    uint8_t display_mode, source, trigger_mode, action, mailbox, mailbox_address;
    uint32_t exposure_us, period_us;
    uint32_t pattern_lut[SIM_DLPC350_LUT_ENTRIES];
    uint16_t pattern_written;
    uint8_t image_lut[SIM_DLPC350_IMAGE_LUT];
    uint16_t image_written;
    uint8_t lut_config[4];
    uint8_t validation;
    uint32_t validation_polls;
    bool validated_ok;
    uint16_t position;
    int16_t image_pointer;
    uint8_t hardware_status;
    uint32_t triggers_ignored, refusal_count;
    char refusals[SIM_DLPC350_REFUSALS][SIM_DLPC350_REFUSAL_TEXT]; /* the last ones, a ring */
    /* the I2C side */
    uint8_t in[SIM_DLPC350_COMMAND_MAX];
    uint16_t in_len;
    bool addressed_read, in_overflow;
    uint8_t out[1u + DLPC350_MAX_READ];
    uint8_t out_len, out_pos;
    uint32_t busy_reads; /* fault: this many next status reads say "not ready" */
    bool busy_now;       /* the read under way is one of them */
    struct sim_i2c_target target;
};

void sim_dlpc350_init(struct sim_dlpc350 *s, const struct sim_dlpc350_image *flash);
/* Power lost and back: every setting gone, the flash kept. */
void sim_dlpc350_power_cycle(struct sim_dlpc350 *s);
/* One TRIG_IN_1 pulse; false when the sequence is not running (counted). */
bool sim_dlpc350_trigger(struct sim_dlpc350 *s, struct sim_dlpc350_shown *shown);
/* The i-th most recent refusal (0 = last), or NULL. */
const char *sim_dlpc350_refusal(const struct sim_dlpc350 *s, uint32_t i);
/* Parses "IDX:DEPTH:SLOTS,..." into flash (zeroed first); false on a bad spec. */
bool sim_dlpc350_parse_flash(const char *spec, struct sim_dlpc350_image *flash);

#endif
