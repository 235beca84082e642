/* The projector bridge: PROJECTOR_LINK frames in on its own serial port, each
 * COMMAND forwarded to the DLPC350 over I2C, one answer frame back.
 *
 * One transaction at a time, and never blocking: brg_bridge_poll() does a
 * bounded amount of work (at most BRG_POLL_BYTES input bytes, one I2C poll)
 * and returns, so the trigger application sharing the main loop is never held
 * up behind the projector.  Every wait has a deadline:
 *   - each I2C transfer: brg_i2c_transfer_timeout_us (then abort + bus recovery,
 *     BRIDGE_ERROR 5);
 *   - a controller that NAKs its address or reports "not ready": retried every
 *     BRG_RETRY_US for BRG_ANSWER_WAIT_US per phase (then BRIDGE_ERROR 4).
 * Worst case for one command at 100 kHz: under 250 ms, below the daemon's
 * default 500 ms reply timeout. */
#ifndef BRG_BRIDGE_H
#define BRG_BRIDGE_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "brg/dlpc350.h"
#include "brg/i2c.h"
#include "brg/link.h"

#define BRG_POLL_BYTES 64u
#define BRG_RETRY_US 500u
#define BRG_ANSWER_WAIT_US 50000u
/* A frame whose bytes stop for this long is dropped (a host that died mid-frame). */
#define BRG_FRAME_GAP_US 100000u
#define BRG_OUT_MAX (BRG_HEADER + DLPC350_REPLY_HEADER + DLPC350_MAX_READ + 2u)

/* The bridge's serial port (the board's second UART, or a pty). */
struct brg_serial {
    void *ctx;
    bool (*rx_pop)(void *ctx, uint8_t *byte);
    size_t (*tx_free)(void *ctx);
    void (*tx_write)(void *ctx, const uint8_t *data, size_t len);
};

struct brg_info {
    uint8_t board;   /* trg_board_id */
    uint8_t address; /* the controller's 7-bit I2C address */
    uint32_t build_id;
};

struct brg_counters {
    uint32_t frames, commands, replies, nacks, forwarded, infos;
    uint32_t errors[8]; /* per enum brg_error */
    uint32_t address_retries, status_retries, timeouts, recoveries, recoveries_failed;
    uint32_t partial_frames_dropped;
};

enum brg_phase { BRG_IDLE = 0, BRG_SEND_COMMAND, BRG_READ_ANSWER };

struct brg_bridge {
    struct brg_rx rx;
    const struct brg_serial *serial;
    const struct brg_i2c_master *i2c;
    struct brg_info info;
    uint8_t phase; /* enum brg_phase */
    /* the transaction under way */
    const struct dlpc350_command *cmd;
    uint8_t flags, seq;
    struct brg_i2c_transfer xfer;
    uint64_t xfer_deadline_us, phase_deadline_us, retry_at_us;
    bool retry_pending;
    uint8_t answer[1u + DLPC350_MAX_READ];
    /* the answer frame leaving on the serial port */
    uint8_t out[BRG_OUT_MAX];
    uint8_t out_len, out_sent;
    bool input_pending;       /* an event was handled: more may be buffered */
    uint64_t last_byte_us;    /* when the last input byte arrived */
    struct brg_counters count;
    struct brg_recovery last_recovery;
};

/* Resets the bridge and, if SDA is held low, recovers the bus once. */
void brg_bridge_init(struct brg_bridge *b, const struct brg_serial *serial,
                     const struct brg_i2c_master *i2c, const struct brg_info *info);
void brg_bridge_poll(struct brg_bridge *b, uint64_t now_us);
/* True while a transaction runs, an answer is leaving or input is buffered:
 * the board must poll again soon instead of sleeping. */
bool brg_bridge_busy(const struct brg_bridge *b);

#endif
