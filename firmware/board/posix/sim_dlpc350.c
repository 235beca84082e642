/* Simulated DLPC350 behind I2C (see sim_dlpc350.h).  The rules follow
 * sim_projector.py's SimDLPC350 line by line; keep the two in step. */
#include "sim_dlpc350.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum {
    DISPLAY_VIDEO = 0, DISPLAY_PATTERN = 1,
    SOURCE_VIDEO_PORT = 0, SOURCE_FLASH = 3,
    TRIGGER_MODE_VSYNC = 0, TRIGGER_MODE_EXTERNAL = 1,
    ACTION_STOP = 0, ACTION_PAUSE = 1, ACTION_START = 2,
    MAILBOX_CLOSED = 0, MAILBOX_IMAGE = 1, MAILBOX_PATTERN = 2,
    BLACK_FILL_US = 230,
    VALIDATION_BUSY = 0x80, VALIDATION_ERRORS = 0x1B, /* bits 0, 1, 3, 4 refuse a start */
    STATUS_OK = DLPC350_STATUS_DONE, STATUS_REFUSED = DLPC350_STATUS_DONE | DLPC350_STATUS_ERROR,
};

/* I2C sub-addresses (read form) of the commands handled below. */
enum {
    I2C_VERSION = 0x11, I2C_HW_STATUS = 0x20, I2C_SYS_STATUS = 0x21, I2C_MAIN_STATUS = 0x22,
    I2C_START_STOP = 0x65, I2C_EXPOSURE_PERIOD = 0x66, I2C_DISPLAY_MODE = 0x69,
    I2C_PATTERN_SOURCE = 0x6F, I2C_TRIGGER_MODE = 0x70, I2C_LUT_CONFIG = 0x75,
    I2C_MAILBOX_ADDRESS = 0x76, I2C_MAILBOX_CONTROL = 0x77, I2C_MAILBOX_DATA = 0x78,
    I2C_VALIDATE = 0x7D,
};

static const uint16_t min_exposure_us[9] = {0, 235, 700, 1570, 1700, 2000, 2500, 4500, 8333};
static const uint8_t patterns_per_image[9] = {0, 24, 12, 8, 6, 4, 4, 3, 3};

struct lut_entry {
    uint8_t trigger, number, bit_depth;
    bool invert, insert_black, buffer_swap;
};

static struct lut_entry entry_at(const struct sim_dlpc350 *s, unsigned i)
{
    const uint32_t w = s->pattern_lut[i % SIM_DLPC350_LUT_ENTRIES];
    return (struct lut_entry){(uint8_t)(w & 3u), (uint8_t)((w >> 2) & 0x3Fu),
                              (uint8_t)((w >> 8) & 0xFu), (w >> 16) & 1u, (w >> 17) & 1u,
                              (w >> 18) & 1u};
}

static unsigned n_entries(const struct sim_dlpc350 *s) { return s->lut_config[0] + 1u; }
/* The entries that exist of those the LUT config names (the LUT holds 128). */
static unsigned n_stored(const struct sim_dlpc350 *s)
{
    const unsigned n = n_entries(s);
    return n < SIM_DLPC350_LUT_ENTRIES ? n : SIM_DLPC350_LUT_ENTRIES;
}
static unsigned n_images(const struct sim_dlpc350 *s) { return s->lut_config[3] + 1u; }
static bool running(const struct sim_dlpc350 *s) { return s->action == ACTION_START; }

static void refuse(struct sim_dlpc350 *s, const struct dlpc350_command *cmd, const char *fmt, ...)
{
    char *text = s->refusals[s->refusal_count % SIM_DLPC350_REFUSALS];
    int n = cmd ? snprintf(text, SIM_DLPC350_REFUSAL_TEXT, "0x%04X (%s): ", cmd->usb, cmd->name)
                : 0;
    if (n < 0) n = 0;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text + n, SIM_DLPC350_REFUSAL_TEXT - (size_t)n, fmt, ap);
    va_end(ap);
    s->refusal_count++;
}

const char *sim_dlpc350_refusal(const struct sim_dlpc350 *s, uint32_t i)
{
    if (i >= s->refusal_count || i >= SIM_DLPC350_REFUSALS) return NULL;
    return s->refusals[(s->refusal_count - 1u - i) % SIM_DLPC350_REFUSALS];
}

/* ---------------------------------------------------------------- validation */
/* The stored pattern an entry shows out of flash image `image` exists. */
static bool slot_exists(const struct sim_dlpc350 *s, uint8_t image, const struct lut_entry *e)
{
    const struct sim_dlpc350_image *stored = &s->flash[image];
    return stored->bit_depth != 0u && stored->bit_depth == e->bit_depth &&
           e->number < stored->slots;
}

static uint8_t validate(const struct sim_dlpc350 *s)
{
    uint8_t bits = 0;
    const unsigned n = n_stored(s);
    bool bad_depth = false, bad_number = false, any_black = false;
    unsigned swaps = 0, need_us = 0;
    for (unsigned i = 0; i < n; i++) {
        const struct lut_entry e = entry_at(s, i);
        const bool depth_ok = e.bit_depth >= 1u && e.bit_depth <= 8u;
        bad_depth |= !depth_ok;
        bad_number |= !depth_ok || e.number >= patterns_per_image[e.bit_depth];
        if (depth_ok && min_exposure_us[e.bit_depth] > need_us) need_us = min_exposure_us[e.bit_depth];
        swaps += e.buffer_swap;
        any_black |= e.insert_black;
    }
    if (s->exposure_us == 0u || s->exposure_us > s->period_us || bad_depth ||
        s->exposure_us < need_us)
        bits |= 1u << 0;
    if (n_entries(s) > s->pattern_written || bad_number) {
        bits |= 1u << 1;
    } else if (s->source == SOURCE_FLASH) {
        const unsigned images = n_images(s);
        bool bad = !entry_at(s, 0).buffer_swap || swaps > images || images > s->image_written;
        int pointer = -1;
        for (unsigned i = 0; i < n && !bad; i++) {
            const struct lut_entry e = entry_at(s, i);
            if (e.buffer_swap) pointer = (pointer + 1) % (int)images;
            bad = !slot_exists(s, s->image_lut[pointer], &e);
        }
        if (bad) bits |= 1u << 1;
    }
    for (unsigned i = 0; i < n; i++) { /* entry 0's predecessor is the last entry */
        const struct lut_entry e = entry_at(s, i), before = entry_at(s, (i + n - 1u) % n);
        if ((e.trigger == 1u || e.trigger == 2u) && !before.insert_black) bits |= 1u << 3;
    }
    if ((any_black || s->exposure_us != s->period_us) &&
        (int64_t)s->period_us - (int64_t)s->exposure_us < BLACK_FILL_US)
        bits |= 1u << 4;
    return bits;
}

/* -------------------------------------------------------------------- reads */
static void put_u32(uint8_t *p, uint32_t v)
{
    for (unsigned i = 0; i < 4u; i++) p[i] = (uint8_t)(v >> (8u * i));
}

/* Fills out[1..] with the command's read data; false when refused. */
static bool read_value(struct sim_dlpc350 *s, const struct dlpc350_command *cmd, uint8_t *d)
{
    switch (cmd->i2c) {
    case I2C_VERSION:
        memset(d, 0, 16);
        put_u32(d, 0x03000000u);
        put_u32(d + 4, 0x03000000u);
        return true;
    case I2C_HW_STATUS: d[0] = s->hardware_status; return true;
    case I2C_SYS_STATUS: d[0] = 0x01; return true;
    case I2C_MAIN_STATUS: d[0] = running(s) ? 0x02 : 0x00; return true;
    case I2C_DISPLAY_MODE: d[0] = s->display_mode; return true;
    case I2C_PATTERN_SOURCE: d[0] = s->source; return true;
    case I2C_TRIGGER_MODE: d[0] = s->trigger_mode; return true;
    case I2C_START_STOP: d[0] = s->action; return true;
    case I2C_EXPOSURE_PERIOD:
        put_u32(d, s->exposure_us);
        put_u32(d + 4, s->period_us);
        return true;
    case I2C_LUT_CONFIG: memcpy(d, s->lut_config, 4); return true;
    case I2C_MAILBOX_ADDRESS: d[0] = s->mailbox_address; return true;
    case I2C_MAILBOX_CONTROL: d[0] = s->mailbox; return true;
    case I2C_VALIDATE:
        s->validation_polls++; /* the first poll after a validate reports busy */
        d[0] = (uint8_t)(s->validation | (s->validation_polls == 1u ? VALIDATION_BUSY : 0u));
        return true;
    default:
        refuse(s, cmd, "not readable this way");
        return false;
    }
}

static void read_request(struct sim_dlpc350 *s, const uint8_t *p, uint16_t n)
{
    const struct dlpc350_command *cmd = n >= 2u ? dlpc350_by_i2c(p[1]) : NULL;
    s->out_len = 1;
    s->out[0] = STATUS_REFUSED;
    if (!cmd) {
        refuse(s, NULL, "read of unknown sub-address 0x%02X", n >= 2u ? p[1] : 0u);
        return;
    }
    if (cmd->read_len == 0u || n != 2u) {
        refuse(s, cmd, "not readable this way");
        return;
    }
    if (!read_value(s, cmd, &s->out[1])) return;
    s->out[0] = STATUS_OK;
    s->out_len = (uint8_t)(1u + cmd->read_len);
}

/* ------------------------------------------------------------------- writes */
static bool start_stop(struct sim_dlpc350 *s, const struct dlpc350_command *cmd, uint8_t value)
{
    if (value != ACTION_STOP && value != ACTION_PAUSE && value != ACTION_START) {
        refuse(s, cmd, "action %u not 0, 1 or 2", value);
        return false;
    }
    if (value == ACTION_START) {
        if (s->display_mode != DISPLAY_PATTERN) {
            refuse(s, cmd, "not in pattern display mode");
            return false;
        }
        if (!s->validated_ok) {
            s->hardware_status |= 0x80u; /* sequencer error */
            refuse(s, cmd, "the sequence has not passed validation");
            return false;
        }
        if (s->action == ACTION_STOP) s->position = 0, s->image_pointer = -1;
    } else if (value == ACTION_STOP) {
        s->position = 0;
        s->image_pointer = -1;
    }
    s->action = value;
    return true;
}

static bool mailbox_data(struct sim_dlpc350 *s, const struct dlpc350_command *cmd,
                         const uint8_t *data, uint16_t len)
{
    if (s->mailbox == MAILBOX_PATTERN) {
        if (!len || len % 3u) {
            refuse(s, cmd, "pattern LUT data of %u bytes is not whole 3-byte entries", len);
            return false;
        }
        const unsigned count = len / 3u;
        if (s->mailbox_address + count > SIM_DLPC350_LUT_ENTRIES) {
            refuse(s, cmd, "pattern LUT entries %u..%u beyond %u", s->mailbox_address,
                   s->mailbox_address + count - 1u, SIM_DLPC350_LUT_ENTRIES);
            return false;
        }
        for (unsigned i = 0; i < count; i++)
            s->pattern_lut[s->mailbox_address + i] = (uint32_t)data[3u * i] |
                                                      (uint32_t)data[3u * i + 1u] << 8 |
                                                      (uint32_t)data[3u * i + 2u] << 16;
        s->mailbox_address = (uint8_t)(s->mailbox_address + count);
        if (s->mailbox_address > s->pattern_written) s->pattern_written = s->mailbox_address;
        return true;
    }
    if (s->mailbox == MAILBOX_IMAGE) {
        if (!len || s->mailbox_address + len > SIM_DLPC350_IMAGE_LUT) {
            refuse(s, cmd, "image LUT of %u entries at %u beyond %u", len, s->mailbox_address,
                   SIM_DLPC350_IMAGE_LUT);
            return false;
        }
        memcpy(&s->image_lut[s->mailbox_address], data, len);
        s->mailbox_address = (uint8_t)(s->mailbox_address + len);
        if (s->mailbox_address > s->image_written) s->image_written = s->mailbox_address;
        return true;
    }
    refuse(s, cmd, "no mailbox open");
    return false;
}

static bool write_value(struct sim_dlpc350 *s, const struct dlpc350_command *cmd,
                        const uint8_t *data, uint16_t len)
{
    const uint8_t value = len ? data[0] : 0u;
    if (cmd->i2c == I2C_START_STOP) return start_stop(s, cmd, value);
    if (cmd->i2c == I2C_VALIDATE) {
        s->validation = validate(s);
        s->validation_polls = 0;
        s->validated_ok = !(s->validation & VALIDATION_ERRORS);
        return true;
    }
    s->validated_ok = false;
    switch (cmd->i2c) {
    case I2C_DISPLAY_MODE:
        if (value != DISPLAY_VIDEO && value != DISPLAY_PATTERN) {
            refuse(s, cmd, "display mode %u not 0 or 1", value);
            return false;
        }
        s->display_mode = value;
        return true;
    case I2C_PATTERN_SOURCE:
        if (value != SOURCE_VIDEO_PORT && value != SOURCE_FLASH) {
            refuse(s, cmd, "pattern source %u not 0 or 3", value);
            return false;
        }
        s->source = value;
        return true;
    case I2C_TRIGGER_MODE:
        if (value > 4u) {
            refuse(s, cmd, "trigger mode %u not 0..4", value);
            return false;
        }
        s->trigger_mode = value;
        return true;
    case I2C_EXPOSURE_PERIOD:
        s->exposure_us = (uint32_t)data[0] | (uint32_t)data[1] << 8 | (uint32_t)data[2] << 16 |
                         (uint32_t)data[3] << 24;
        s->period_us = (uint32_t)data[4] | (uint32_t)data[5] << 8 | (uint32_t)data[6] << 16 |
                       (uint32_t)data[7] << 24;
        return true;
    case I2C_LUT_CONFIG: memcpy(s->lut_config, data, 4); return true;
    case I2C_MAILBOX_CONTROL:
        if (value > 3u) {
            refuse(s, cmd, "mailbox %u not 0..3", value);
            return false;
        }
        s->mailbox = value;
        s->mailbox_address = 0;
        return true;
    case I2C_MAILBOX_ADDRESS:
        if (value >= SIM_DLPC350_LUT_ENTRIES) {
            refuse(s, cmd, "mailbox address %u beyond 0..%u", value, SIM_DLPC350_LUT_ENTRIES - 1u);
            return false;
        }
        s->mailbox_address = value;
        return true;
    case I2C_MAILBOX_DATA: return mailbox_data(s, cmd, data, len);
    default: return true;
    }
}

/* Configuration is refused while the sequence runs. */
static bool is_config(uint8_t sub)
{
    return sub == I2C_DISPLAY_MODE || sub == I2C_PATTERN_SOURCE || sub == I2C_TRIGGER_MODE ||
           sub == I2C_EXPOSURE_PERIOD || sub == I2C_LUT_CONFIG || sub == I2C_MAILBOX_CONTROL ||
           sub == I2C_MAILBOX_ADDRESS || sub == I2C_MAILBOX_DATA;
}

static void write_command(struct sim_dlpc350 *s, const uint8_t *p, uint16_t n)
{
    const uint8_t sub = (uint8_t)(p[0] & 0x7Fu);
    const struct dlpc350_command *cmd = dlpc350_by_i2c(sub);
    const uint16_t len = (uint16_t)(n - 1u);
    bool ok = false;
    if (!cmd) refuse(s, NULL, "write to unknown sub-address 0x%02X", p[0]);
    else if (cmd->write_len == DLPC350_NO_WRITE) refuse(s, cmd, "read-only");
    else if (cmd->write_len != DLPC350_VARIABLE && len != cmd->write_len)
        refuse(s, cmd, "needs %u data bytes, got %u", cmd->write_len, len);
    else if (is_config(sub) && running(s)) refuse(s, cmd, "stop the pattern sequence first");
    else ok = write_value(s, cmd, &p[1], len);
    s->out[0] = ok ? STATUS_OK : STATUS_REFUSED;
    s->out_len = 1;
}

/* ---------------------------------------------------------------- I2C side */
static bool on_address(void *ctx, bool read)
{
    struct sim_dlpc350 *s = ctx;
    s->addressed_read = read;
    s->in_len = 0;
    s->in_overflow = false;
    s->out_pos = 0;
    s->busy_now = read && s->busy_reads > 0u;
    if (s->busy_now) s->busy_reads--;
    return true;
}

static bool on_write(void *ctx, uint8_t byte)
{
    struct sim_dlpc350 *s = ctx;
    if (s->in_len >= sizeof s->in) {
        s->in_overflow = true;
        return false; /* the command buffer is full: NAK */
    }
    s->in[s->in_len++] = byte;
    return true;
}

static uint8_t on_read(void *ctx)
{
    struct sim_dlpc350 *s = ctx;
    if (s->busy_now) return 0x00; /* "not ready": the master reads again */
    return s->out_pos < s->out_len ? s->out[s->out_pos++] : 0xFFu;
}

static void on_stop(void *ctx)
{
    struct sim_dlpc350 *s = ctx;
    if (s->addressed_read || s->in_len == 0u) return;
    if (s->in_overflow) {
        refuse(s, NULL, "command of more than %u bytes", (unsigned)sizeof s->in);
        s->out[0] = STATUS_REFUSED;
        s->out_len = 1;
    } else if (s->in[0] == DLPC350_I2C_READ_REQUEST) {
        read_request(s, s->in, s->in_len);
    } else if (s->in[0] & DLPC350_I2C_WRITE) {
        write_command(s, s->in, s->in_len);
    } else {
        refuse(s, NULL, "sub-address 0x%02X written without the read request 0x15", s->in[0]);
        s->out[0] = STATUS_REFUSED;
        s->out_len = 1;
    }
    s->in_len = 0;
}

/* ------------------------------------------------------------------ public */
void sim_dlpc350_power_cycle(struct sim_dlpc350 *s)
{
    const struct sim_i2c_target target = {s, on_address, on_write, on_read, on_stop};
    struct sim_dlpc350_image flash[SIM_DLPC350_FLASH_IMAGES];
    memcpy(flash, s->flash, sizeof flash);
    const uint32_t busy = s->busy_reads;
    memset(s, 0, sizeof *s);
    memcpy(s->flash, flash, sizeof flash);
    s->display_mode = DISPLAY_VIDEO;
    s->source = SOURCE_VIDEO_PORT;
    s->trigger_mode = TRIGGER_MODE_VSYNC;
    s->validation = 0x1F; /* nothing validated yet: every error bit set */
    s->action = ACTION_STOP;
    s->image_pointer = -1;
    s->hardware_status = 0x01;
    s->busy_reads = busy;
    s->target = target;
}

void sim_dlpc350_init(struct sim_dlpc350 *s, const struct sim_dlpc350_image *flash)
{
    memset(s, 0, sizeof *s);
    if (flash) memcpy(s->flash, flash, sizeof s->flash);
    sim_dlpc350_power_cycle(s);
}

bool sim_dlpc350_trigger(struct sim_dlpc350 *s, struct sim_dlpc350_shown *shown)
{
    if (!running(s) || s->trigger_mode != TRIGGER_MODE_EXTERNAL) {
        s->triggers_ignored++;
        return false;
    }
    const struct lut_entry e = entry_at(s, s->position);
    if (e.buffer_swap) s->image_pointer = (int16_t)((s->image_pointer + 1) % (int)n_images(s));
    const uint8_t image = s->image_lut[s->image_pointer < 0 ? SIM_DLPC350_IMAGE_LUT - 1u
                                                            : (unsigned)s->image_pointer];
    *shown = (struct sim_dlpc350_shown){(uint8_t)s->position, image, e.number, e.bit_depth,
                                        e.invert};
    s->position++;
    if (s->position >= n_entries(s)) {
        s->position = 0;
        s->image_pointer = -1;
        if (!s->lut_config[1]) s->action = ACTION_STOP;
    }
    return true;
}

bool sim_dlpc350_parse_flash(const char *spec, struct sim_dlpc350_image *flash)
{
    memset(flash, 0, SIM_DLPC350_FLASH_IMAGES * sizeof *flash);
    const char *p = spec;
    while (*p) {
        char *end;
        const unsigned long index = strtoul(p, &end, 10);
        if (end == p || *end != ':' || index >= SIM_DLPC350_FLASH_IMAGES) return false;
        p = end + 1;
        const unsigned long depth = strtoul(p, &end, 10);
        if (end == p || *end != ':' || depth < 1u || depth > 8u) return false;
        p = end + 1;
        const unsigned long slots = strtoul(p, &end, 10);
        if (end == p || slots < 1u || slots > patterns_per_image[depth]) return false;
        flash[index] = (struct sim_dlpc350_image){(uint8_t)depth, (uint8_t)slots};
        p = end;
        if (*p == ',') p++;
        else if (*p) return false;
    }
    return true;
}
