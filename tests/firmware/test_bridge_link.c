/* The projector link's framing in C (brg/link.h): byte-exact against the
 * shared vectors in tests/vectors/projector_frames.json (which the daemon's
 * tests read too), resynchronisation after corrupted frames, bounded memory. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "brg/link.h"

#ifndef BRG_VECTORS_PATH
#error "BRG_VECTORS_PATH must name tests/vectors/projector_frames.json"
#endif

static char json[65536];

struct vector {
    char name[64];
    int type, error;
    uint8_t payload[BRG_MAX_PAYLOAD], wire[BRG_MAX_FRAME];
    size_t payload_len, wire_len;
};

static size_t unhex(const char *hex, uint8_t *out, size_t cap)
{
    size_t n = 0;
    while (hex[0] && hex[0] != '"' && hex[1] && n < cap) {
        unsigned v;
        assert_int_equal(sscanf(hex, "%2x", &v), 1);
        out[n++] = (uint8_t)v;
        hex += 2;
    }
    return n;
}

/* The value of `"key": ` inside the object starting at obj (before the next object). */
static const char *field(const char *obj, const char *key)
{
    char pattern[48];
    snprintf(pattern, sizeof pattern, "\"%s\": ", key);
    const char *end = strchr(obj, '}');
    const char *at = strstr(obj, pattern);
    if (!at || (end && at > end)) return NULL;
    at += strlen(pattern);
    return *at == '"' ? at + 1 : at;
}

/* Reads the entries of the array "section"; returns how many. */
static unsigned load(const char *section, struct vector *out, unsigned max)
{
    char pattern[48];
    snprintf(pattern, sizeof pattern, "\"%s\": [", section);
    const char *at = strstr(json, pattern);
    assert_non_null(at);
    const char *stop = strchr(at, ']');
    unsigned n = 0;
    while ((at = strstr(at + 1, "{")) && at < stop && n < max) {
        struct vector *v = &out[n++];
        memset(v, 0, sizeof *v);
        const char *name = field(at, "name");
        assert_non_null(name);
        snprintf(v->name, sizeof v->name, "%.*s", (int)(strchr(name, '"') - name), name);
        const char *type = field(at, "type"), *error = field(at, "error");
        v->type = type ? atoi(type) : -1;
        v->error = error ? atoi(error) : 0;
        const char *payload = field(at, "payload_hex");
        if (payload) v->payload_len = unhex(payload, v->payload, sizeof v->payload);
        v->wire_len = unhex(field(at, "wire_hex"), v->wire, sizeof v->wire);
    }
    return n;
}

static struct vector vectors[32], malformed[16];
static unsigned n_vectors, n_malformed;

static int read_vectors(void **state)
{
    (void)state;
    FILE *f = fopen(BRG_VECTORS_PATH, "r");
    if (!f) return -1;
    const size_t n = fread(json, 1, sizeof json - 1u, f);
    fclose(f);
    json[n] = '\0';
    n_vectors = load("vectors", vectors, 32);
    n_malformed = load("malformed", malformed, 16);
    return n_vectors >= 8u && n_malformed >= 3u ? 0 : -1;
}

static bool from_host(int type) { return type == BRG_TYPE_COMMAND || type == BRG_TYPE_HELLO; }

static enum brg_rx_event feed(struct brg_rx *rx, const uint8_t *b, size_t n, unsigned *frames)
{
    enum brg_rx_event last = BRG_RX_NONE;
    for (size_t i = 0; i < n; i++) {
        assert_true(brg_rx_push(rx, b[i]));
        for (enum brg_rx_event ev; (ev = brg_rx_next(rx)) != BRG_RX_NONE;) {
            last = ev;
            if (ev == BRG_RX_FRAME && frames) (*frames)++;
            if (ev != BRG_RX_FRAME) return ev;
        }
    }
    return last;
}

static void test_encoder_matches_vectors(void **state)
{
    (void)state;
    for (unsigned i = 0; i < n_vectors; i++) {
        uint8_t out[BRG_MAX_FRAME];
        const size_t n = brg_frame_encode(out, sizeof out, (uint8_t)vectors[i].type,
                                          vectors[i].payload, vectors[i].payload_len);
        if (n != vectors[i].wire_len || memcmp(out, vectors[i].wire, n) != 0)
            fail_msg("vector %s: encoded frame differs", vectors[i].name);
    }
}

static void test_parser_reads_vectors_byte_by_byte(void **state)
{
    (void)state;
    for (unsigned i = 0; i < n_vectors; i++) {
        const struct vector *v = &vectors[i];
        struct brg_rx rx;
        brg_rx_init(&rx, !from_host(v->type));
        unsigned frames = 0;
        assert_int_equal(feed(&rx, v->wire, v->wire_len, &frames), BRG_RX_FRAME);
        assert_int_equal(frames, 1);
        assert_int_equal(rx.type, v->type);
        assert_int_equal(rx.payload_len, v->payload_len);
        assert_memory_equal(rx.payload, v->payload, v->payload_len);
        assert_int_equal(brg_rx_next(&rx), BRG_RX_NONE);
        assert_int_equal(rx.skipped, 0);
    }
}

static void test_malformed_frames_give_their_fault_then_the_next_frame(void **state)
{
    (void)state;
    static const enum brg_rx_event fault_of[] = {0, BRG_RX_BAD_CRC, BRG_RX_BAD_LENGTH,
                                                 BRG_RX_BAD_TYPE};
    uint8_t hello_wire[16];
    const size_t hello_len = brg_frame_encode(hello_wire, sizeof hello_wire, BRG_TYPE_HELLO, NULL, 0);
    for (unsigned i = 0; i < n_malformed; i++) {
        const struct vector *v = &malformed[i];
        assert_true(v->error >= 1 && v->error <= 3);
        struct brg_rx rx;
        brg_rx_init(&rx, false);
        if (feed(&rx, v->wire, v->wire_len, NULL) != fault_of[v->error])
            fail_msg("malformed %s: not reported as error %d", v->name, v->error);
        unsigned frames = 0;
        (void)feed(&rx, hello_wire, hello_len, &frames);
        if (frames != 1u || rx.type != BRG_TYPE_HELLO)
            fail_msg("malformed %s: the good frame after it was lost", v->name);
    }
}

static void test_frame_hidden_in_a_corrupted_one_is_found(void **state)
{
    (void)state;
    /* A COMMAND whose payload carries a whole HELLO frame; its CRC is broken.
     * The parser reports the CRC, rescans from one byte after the bad sync and
     * finds the HELLO, as the daemon's decoder does. */
    uint8_t inner[16], outer[64];
    const size_t inner_len = brg_frame_encode(inner, sizeof inner, BRG_TYPE_HELLO, NULL, 0);
    size_t n = brg_frame_encode(outer, sizeof outer, BRG_TYPE_COMMAND, inner, inner_len);
    outer[n - 1u] ^= 0x55u;
    struct brg_rx rx;
    brg_rx_init(&rx, false);
    for (size_t i = 0; i < n; i++) assert_true(brg_rx_push(&rx, outer[i]));
    assert_int_equal(brg_rx_next(&rx), BRG_RX_BAD_CRC);
    assert_int_equal(brg_rx_next(&rx), BRG_RX_FRAME);
    assert_int_equal(rx.type, BRG_TYPE_HELLO);
    assert_int_equal(brg_rx_next(&rx), BRG_RX_NONE);
}

static void test_garbage_before_a_sync_is_skipped_and_counted(void **state)
{
    (void)state;
    const uint8_t garbage[] = {0x00, 0xFF, 0xA5, 0x00, 0x5A, 0xA5};
    uint8_t wire[16];
    const size_t n = brg_frame_encode(wire, sizeof wire, BRG_TYPE_HELLO, NULL, 0);
    struct brg_rx rx;
    brg_rx_init(&rx, false);
    unsigned frames = 0;
    (void)feed(&rx, garbage, sizeof garbage, &frames);
    (void)feed(&rx, wire, n, &frames);
    assert_int_equal(frames, 1);
    assert_int_equal(rx.skipped, sizeof garbage);
}

static void test_memory_stays_bounded_on_random_input(void **state)
{
    (void)state;
    struct brg_rx rx;
    brg_rx_init(&rx, false);
    srand(21);
    for (unsigned i = 0; i < 200000u; i++) {
        /* biased towards syncs and large lengths to reach the long-frame paths */
        const int r = rand() % 8;
        const uint8_t byte = r == 0 ? 0xA5u : r == 1 ? 0x5Au : r == 2 ? 0x01u : (uint8_t)rand();
        assert_true(brg_rx_push(&rx, byte));
        while (brg_rx_next(&rx) != BRG_RX_NONE) {
            assert_true(rx.payload_len <= BRG_MAX_PAYLOAD);
        }
        assert_true(rx.len < BRG_MAX_FRAME);
    }
}

static void test_encoder_refuses_what_does_not_fit(void **state)
{
    (void)state;
    static uint8_t payload[BRG_MAX_PAYLOAD + 1u], out[BRG_MAX_FRAME + 8u];
    assert_int_equal(brg_frame_encode(out, sizeof out, BRG_TYPE_COMMAND, payload, sizeof payload), 0);
    assert_int_equal(brg_frame_encode(out, 8, BRG_TYPE_COMMAND, payload, 2), 0);
    assert_int_equal(brg_frame_encode(out, sizeof out, BRG_TYPE_COMMAND, payload, BRG_MAX_PAYLOAD),
                     BRG_MAX_FRAME);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_encoder_matches_vectors),
        cmocka_unit_test(test_parser_reads_vectors_byte_by_byte),
        cmocka_unit_test(test_malformed_frames_give_their_fault_then_the_next_frame),
        cmocka_unit_test(test_frame_hidden_in_a_corrupted_one_is_found),
        cmocka_unit_test(test_garbage_before_a_sync_is_skipped_and_counted),
        cmocka_unit_test(test_memory_stays_bounded_on_random_input),
        cmocka_unit_test(test_encoder_refuses_what_does_not_fit),
    };
    return cmocka_run_group_tests(tests, read_vectors, NULL);
}
