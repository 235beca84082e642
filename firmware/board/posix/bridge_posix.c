/* Posix board: bridge core + simulated DLPC350 on a second pty (bridge_posix.h). */
#define _GNU_SOURCE
#include "bridge_posix.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "brg/bridge.h"
#include "posix_board.h"
#include "sim_dlpc350.h"
#include "sim_i2c.h"
#include "trg/board.h"
#include "trg/protocol.h"

static struct {
    bool enabled;
    int master;
    struct posix_tx tx;
    struct sim_dlpc350 dlpc;
    struct sim_i2c_bus bus;
    struct brg_i2c_master i2c;
    struct brg_serial serial;
    struct brg_bridge bridge;
    uint8_t rx[4096];
    size_t rx_head, rx_len;
} pb;

static bool rx_pop(void *ctx, uint8_t *byte)
{
    (void)ctx;
    if (!pb.rx_len) return false;
    *byte = pb.rx[pb.rx_head];
    pb.rx_head = (pb.rx_head + 1u) % sizeof pb.rx;
    pb.rx_len--;
    return true;
}

static size_t tx_free(void *ctx)
{
    (void)ctx;
    return posix_tx_free(&pb.tx);
}

static void tx_write(void *ctx, const uint8_t *data, size_t len)
{
    (void)ctx;
    posix_tx_write(&pb.tx, data, len);
}

bool posix_bridge_start(const struct posix_bridge_options *o)
{
    struct sim_dlpc350_image flash[SIM_DLPC350_FLASH_IMAGES];
    if (!sim_dlpc350_parse_flash(o->flash_spec ? o->flash_spec : "", flash)) {
        fprintf(stderr, "packscan-trigger-posix: --flash %s: expected IDX:DEPTH:SLOTS,...\n",
                o->flash_spec);
        return false;
    }
    pb.master = posix_open_pty(o->link_path);
    if (pb.master < 0) return false;
    sim_dlpc350_init(&pb.dlpc, flash);
    sim_i2c_init(&pb.bus, &pb.dlpc.target, o->khz, board_time_us);
    pb.i2c = sim_i2c_master(&pb.bus);
    pb.serial = (struct brg_serial){NULL, rx_pop, tx_free, tx_write};
    brg_bridge_init(&pb.bridge, &pb.serial, &pb.i2c,
                    &(struct brg_info){TRG_BOARD_POSIX, DLPC350_I2C_ADDRESS, TRG_BUILD_ID});
    pb.enabled = true;
    return true;
}

bool posix_bridge_enabled(void) { return pb.enabled; }
int posix_bridge_fd(void) { return pb.enabled ? pb.master : -1; }
bool posix_bridge_output_pending(void) { return pb.enabled && pb.tx.len != 0u; }

void posix_bridge_service(void)
{
    if (!pb.enabled) return;
    uint8_t chunk[256];
    while (pb.rx_len + sizeof chunk <= sizeof pb.rx) {
        const ssize_t n = read(pb.master, chunk, sizeof chunk);
        if (n <= 0) break;
        for (ssize_t i = 0; i < n; i++) pb.rx[(pb.rx_head + pb.rx_len++) % sizeof pb.rx] = chunk[i];
    }
    /* A few passes: an answer that needs no bus goes out in the same service. */
    for (unsigned i = 0; i < 4u; i++) brg_bridge_poll(&pb.bridge, board_time_us());
    posix_tx_flush(&pb.tx, pb.master);
}

uint32_t posix_bridge_max_wait_us(void)
{
    if (!pb.enabled) return UINT32_MAX;
    if (pb.bridge.phase != BRG_IDLE) return 50u; /* bus time is short: poll soon */
    return brg_bridge_busy(&pb.bridge) || pb.rx_len ? 0u : UINT32_MAX;
}

void posix_bridge_projector_pulse(void)
{
    struct sim_dlpc350_shown shown;
    if (pb.enabled) (void)sim_dlpc350_trigger(&pb.dlpc, &shown);
}

/* ------------------------------------------------------------------ control */
static void reply_state(void)
{
    const struct sim_dlpc350 *s = &pb.dlpc;
    printf("state display=%u source=%u trigger=%u action=%u exposure=%u period=%u "
           "lut=%02x%02x%02x%02x validation=0x%02x hw=0x%02x written=%u images=%u "
           "refusals=%u ignored=%u\n",
           s->display_mode, s->source, s->trigger_mode, s->action, s->exposure_us, s->period_us,
           s->lut_config[0], s->lut_config[1], s->lut_config[2], s->lut_config[3], s->validation,
           s->hardware_status, s->pattern_written, s->image_written, s->refusal_count,
           s->triggers_ignored);
}

static void reply_lut(void)
{
    const struct sim_dlpc350 *s = &pb.dlpc;
    unsigned n = s->lut_config[0] + 1u;
    if (n > SIM_DLPC350_LUT_ENTRIES) n = SIM_DLPC350_LUT_ENTRIES;
    printf("lut");
    for (unsigned i = 0; i < n; i++) printf(" %06x", s->pattern_lut[i]);
    printf("\n");
}

static void reply_refusals(void)
{
    printf("refusals ");
    for (uint32_t i = 0;; i++) {
        const char *text = sim_dlpc350_refusal(&pb.dlpc, i);
        if (!text) break;
        printf("%s%s", i ? "|" : "", text);
    }
    printf("\n");
}

static void reply_counters(void)
{
    const struct brg_counters *c = &pb.bridge.count;
    printf("counters frames=%u commands=%u replies=%u nacks=%u forwarded=%u infos=%u "
           "errors=%u,%u,%u,%u,%u,%u,%u timeouts=%u recoveries=%u failed=%u "
           "address_retries=%u status_retries=%u partial=%u scl_pulses=%u aborts=%u\n",
           c->frames, c->commands, c->replies, c->nacks, c->forwarded, c->infos, c->errors[1],
           c->errors[2], c->errors[3], c->errors[4], c->errors[5], c->errors[6], c->errors[7],
           c->timeouts, c->recoveries, c->recoveries_failed, c->address_retries,
           c->status_retries, c->partial_frames_dropped, pb.bus.scl_pulses, pb.bus.aborts);
}

static bool set_fault(const char *name, unsigned long v)
{
    struct sim_i2c_faults *f = &pb.bus.fault;
    if (!strcmp(name, "absent")) f->absent = v != 0u;
    else if (!strcmp(name, "stretch-us")) f->stretch_us = (uint32_t)v;
    else if (!strcmp(name, "stuck-sda") && v <= 255u) sim_i2c_stick_sda(&pb.bus, (uint8_t)v);
    else if (!strcmp(name, "nak-data") && v <= 0xFFFFu) f->nak_data_at = (uint16_t)v;
    else if (!strcmp(name, "bus-error")) f->bus_error = v != 0u;
    else if (!strcmp(name, "busy")) pb.dlpc.busy_reads = (uint32_t)v;
    else return false;
    return true;
}

void posix_bridge_control(const char *line)
{
    char name[32] = "";
    unsigned long value = 0;
    if (!pb.enabled) printf("error no bridge (start with --bridge)\n");
    else if (!strcmp(line, "state")) reply_state();
    else if (!strcmp(line, "lut")) reply_lut();
    else if (!strcmp(line, "refusals")) reply_refusals();
    else if (!strcmp(line, "counters")) reply_counters();
    else if (!strcmp(line, "power-cycle")) {
        sim_dlpc350_power_cycle(&pb.dlpc);
        printf("ok\n");
    } else if (!strcmp(line, "trigger")) {
        struct sim_dlpc350_shown s;
        if (sim_dlpc350_trigger(&pb.dlpc, &s))
            printf("shown %u %u %u %u %u\n", s.lut_index, s.image, s.number, s.bit_depth, s.invert);
        else
            printf("shown none\n");
    } else if (sscanf(line, "fault %31s %lu", name, &value) == 2 && set_fault(name, value)) {
        printf("ok\n");
    } else {
        printf("error unknown control line: %.60s\n", line);
    }
    fflush(stdout);
}

void posix_bridge_stop(const char *link_path)
{
    if (!pb.enabled) return;
    posix_tx_flush(&pb.tx, pb.master);
    if (link_path) unlink(link_path);
    pb.enabled = false;
}
