/* The projector bridge's forwarding state machine (see brg/bridge.h and
 * PROJECTOR_LINK.md). */
#include "brg/bridge.h"

#include <string.h>

#include "trg/version.h"

void brg_bridge_init(struct brg_bridge *b, const struct brg_serial *serial,
                     const struct brg_i2c_master *i2c, const struct brg_info *info)
{
    memset(b, 0, sizeof *b);
    brg_rx_init(&b->rx, false);
    b->serial = serial;
    b->i2c = i2c;
    b->info = *info;
    /* A reset in the middle of a read can leave the controller driving SDA. */
    if (!i2c->pins.sda_read(i2c->pins.ctx)) {
        b->last_recovery = brg_i2c_recover(&i2c->pins);
        b->count.recoveries++;
        if (!b->last_recovery.released) b->count.recoveries_failed++;
    }
}

bool brg_bridge_busy(const struct brg_bridge *b)
{
    return b->phase != BRG_IDLE || b->out_sent < b->out_len || b->input_pending;
}

/* ------------------------------------------------------------------ answers */
static void answer(struct brg_bridge *b, uint8_t type, const uint8_t *payload, size_t len)
{
    b->out_len = (uint8_t)brg_frame_encode(b->out, sizeof b->out, type, payload, len);
    b->out_sent = 0;
    b->phase = BRG_IDLE;
}

static void answer_error(struct brg_bridge *b, uint8_t code)
{
    b->count.errors[code & 7u]++;
    answer(b, BRG_TYPE_ERROR, &code, 1);
}

static void answer_reply(struct brg_bridge *b, bool nack, const uint8_t *data, uint8_t len)
{
    uint8_t packet[DLPC350_REPLY_HEADER + DLPC350_MAX_READ];
    packet[0] = (uint8_t)((b->flags & (DLPC350_FLAG_READ | DLPC350_FLAG_REPLY | DLPC350_FLAG_DEST)) |
                          (nack ? DLPC350_FLAG_NACK : 0u));
    packet[1] = b->seq;
    packet[2] = len;
    packet[3] = 0;
    if (len) memcpy(&packet[DLPC350_REPLY_HEADER], data, len);
    if (nack) b->count.nacks++;
    else b->count.replies++;
    answer(b, BRG_TYPE_REPLY, packet, DLPC350_REPLY_HEADER + (size_t)len);
}

static void answer_info(struct brg_bridge *b)
{
    const uint16_t khz = b->i2c->khz;
    const uint32_t id = b->info.build_id;
    const uint8_t info[BRG_INFO_LEN] = {
        BRG_LINK_VERSION, TRG_FW_MAJOR, TRG_FW_MINOR, TRG_FW_PATCH, b->info.board,
        b->info.address, (uint8_t)khz, (uint8_t)(khz >> 8), (uint8_t)id, (uint8_t)(id >> 8),
        (uint8_t)(id >> 16), (uint8_t)(id >> 24)};
    b->count.infos++;
    answer(b, BRG_TYPE_INFO, info, sizeof info);
}

static void flush_out(struct brg_bridge *b)
{
    const size_t left = (size_t)(b->out_len - b->out_sent);
    if (!left) return;
    size_t n = b->serial->tx_free(b->serial->ctx);
    if (n > left) n = left;
    if (!n) return;
    b->serial->tx_write(b->serial->ctx, &b->out[b->out_sent], n);
    b->out_sent = (uint8_t)(b->out_sent + n);
}

/* --------------------------------------------------------------- transfers */
static void start_transfer(struct brg_bridge *b, uint64_t now_us)
{
    b->xfer_deadline_us = now_us + brg_i2c_transfer_timeout_us(b->xfer.len, b->i2c->khz);
    b->i2c->start(b->i2c->ctx, &b->xfer);
}

static void enter_phase(struct brg_bridge *b, uint8_t phase, uint64_t now_us)
{
    b->phase = phase;
    b->phase_deadline_us = now_us + BRG_ANSWER_WAIT_US;
    b->retry_pending = false;
    start_transfer(b, now_us);
}

/* The controller is absent or not ready: the same transfer again soon, or
 * BRIDGE_ERROR 4 once this phase has waited BRG_ANSWER_WAIT_US. */
static void retry_later(struct brg_bridge *b, uint64_t now_us)
{
    if (now_us + BRG_RETRY_US >= b->phase_deadline_us) {
        answer_error(b, BRG_ERR_NO_ANSWER);
        return;
    }
    b->retry_pending = true;
    b->retry_at_us = now_us + BRG_RETRY_US;
}

/* Abort, free the bus, BRIDGE_ERROR 5.  No retry: a write that was cut off may
 * already have taken effect (mailbox writes advance the mailbox address). */
static void bus_failure(struct brg_bridge *b)
{
    b->i2c->abort(b->i2c->ctx);
    b->last_recovery = brg_i2c_recover(&b->i2c->pins);
    b->count.recoveries++;
    if (!b->last_recovery.released) b->count.recoveries_failed++;
    answer_error(b, BRG_ERR_BUS);
}

static void begin_command(struct brg_bridge *b, uint64_t now_us)
{
    uint8_t *p = b->rx.payload;
    const uint16_t n = b->rx.payload_len;
    b->count.commands++;
    if (n < DLPC350_COMMAND_HEADER || (uint16_t)(p[2] | (uint16_t)p[3] << 8) != n - 4u) {
        answer_error(b, BRG_ERR_PACKET);
        return;
    }
    b->flags = p[0];
    b->seq = p[1];
    b->cmd = dlpc350_by_usb((uint16_t)(p[4] | (uint16_t)p[5] << 8));
    const bool read = (b->flags & DLPC350_FLAG_READ) != 0u;
    if (!b->cmd || (read && b->cmd->read_len == 0u) ||
        (!read && b->cmd->write_len == DLPC350_NO_WRITE)) {
        answer_error(b, BRG_ERR_UNSUPPORTED);
        return;
    }
    /* Rewritten in place: the command's two code bytes become the I2C
     * sub-address(es), the data stays where it is. */
    const uint16_t data_len = (uint16_t)(n - DLPC350_COMMAND_HEADER);
    if (read) {
        p[4] = DLPC350_I2C_READ_REQUEST;
        p[5] = b->cmd->i2c;
        b->xfer = (struct brg_i2c_transfer){b->info.address, false, &p[4], (uint16_t)(2u + data_len)};
    } else {
        p[5] = (uint8_t)(b->cmd->i2c | DLPC350_I2C_WRITE);
        b->xfer = (struct brg_i2c_transfer){b->info.address, false, &p[5], (uint16_t)(1u + data_len)};
    }
    enter_phase(b, BRG_SEND_COMMAND, now_us);
}

static void answer_read(struct brg_bridge *b)
{
    const uint8_t status = b->answer[0];
    const bool read = (b->flags & DLPC350_FLAG_READ) != 0u;
    if (status & DLPC350_STATUS_ERROR) answer_reply(b, true, NULL, 0);
    else answer_reply(b, false, &b->answer[1], read ? b->cmd->read_len : 0u);
}

static void transfer_done(struct brg_bridge *b, uint64_t now_us)
{
    if (b->phase == BRG_SEND_COMMAND) {
        const bool read = (b->flags & DLPC350_FLAG_READ) != 0u;
        if (!read && !(b->flags & DLPC350_FLAG_REPLY)) {
            b->count.forwarded++;
            answer(b, BRG_TYPE_FORWARDED, NULL, 0);
            return;
        }
        b->xfer = (struct brg_i2c_transfer){b->info.address, true, b->answer,
                                            (uint16_t)(1u + (read ? b->cmd->read_len : 0u))};
        enter_phase(b, BRG_READ_ANSWER, now_us);
        return;
    }
    if (!(b->answer[0] & DLPC350_STATUS_DONE)) {
        b->count.status_retries++;
        retry_later(b, now_us);
        return;
    }
    answer_read(b);
}

static void step_transaction(struct brg_bridge *b, uint64_t now_us)
{
    if (b->retry_pending) {
        if (now_us < b->retry_at_us) return;
        b->retry_pending = false;
        start_transfer(b, now_us);
        return;
    }
    switch (b->i2c->poll(b->i2c->ctx)) {
    case BRG_I2C_BUSY:
        if (now_us >= b->xfer_deadline_us) {
            b->count.timeouts++;
            bus_failure(b);
        }
        return;
    case BRG_I2C_DONE:
        transfer_done(b, now_us);
        return;
    case BRG_I2C_NAK_ADDRESS: /* absent, or busy and not listening: nothing was taken */
        b->count.address_retries++;
        retry_later(b, now_us);
        return;
    case BRG_I2C_NAK_DATA:
        answer_error(b, BRG_ERR_BUS);
        return;
    case BRG_I2C_BUS_ERROR:
    default:
        bus_failure(b);
        return;
    }
}

/* ------------------------------------------------------------------- input */
static void handle_event(struct brg_bridge *b, enum brg_rx_event ev, uint64_t now_us)
{
    switch (ev) {
    case BRG_RX_FRAME:
        b->count.frames++;
        if (b->rx.type == BRG_TYPE_HELLO) answer_info(b);
        else begin_command(b, now_us);
        return;
    case BRG_RX_BAD_TYPE: answer_error(b, BRG_ERR_TYPE); return;
    case BRG_RX_BAD_LENGTH: answer_error(b, BRG_ERR_LENGTH); return;
    case BRG_RX_BAD_CRC: answer_error(b, BRG_ERR_CRC); return;
    case BRG_RX_NONE:
    default: return;
    }
}

static void take_input(struct brg_bridge *b, uint64_t now_us)
{
    for (unsigned n = 0;; n++) {
        const enum brg_rx_event ev = brg_rx_next(&b->rx);
        b->input_pending = ev != BRG_RX_NONE || n == BRG_POLL_BYTES;
        if (ev != BRG_RX_NONE) {
            handle_event(b, ev, now_us);
            return;
        }
        uint8_t byte;
        if (n == BRG_POLL_BYTES) return;
        if (!b->serial->rx_pop(b->serial->ctx, &byte)) {
            if (b->rx.len && now_us - b->last_byte_us >= BRG_FRAME_GAP_US) {
                b->count.partial_frames_dropped++;
                brg_rx_clear(&b->rx);
            }
            return;
        }
        b->last_byte_us = now_us;
        (void)brg_rx_push(&b->rx, byte);
    }
}

void brg_bridge_poll(struct brg_bridge *b, uint64_t now_us)
{
    flush_out(b);
    if (b->out_sent < b->out_len) return; /* the last answer is still leaving */
    if (b->phase == BRG_IDLE) take_input(b, now_us);
    else step_transaction(b, now_us);
    flush_out(b);
}
