/* packscan trigger firmware, posix board: the portable core as a host
 * program speaking the protocol on a pseudo-terminal, with the clock taken
 * from CLOCK_MONOTONIC and the GPIO simulated.
 *
 *   packscan-trigger-posix [--link PATH] [--gpio-log FILE]
 *                          [--no-projector-feedback] [--watch-stdin]
 *                          [--bridge [--bridge-link PATH] [--flash SPEC]
 *                           [--i2c-khz 100|400]]
 *
 * Prints the pty slave path as the first line on stdout, then serves until
 * SIGTERM/SIGINT.  --link also makes PATH a symlink to the slave.  The
 * simulated projector answers each projector pulse with a trigger-out edge
 * unless --no-projector-feedback is given.  --watch-stdin exits when stdin
 * reaches end of file (the parent holds a pipe, so the board never outlives
 * it).  --gpio-log appends one line per
 * output edge: "<planned_us> <actual_us> set=0xSS clear=0xCC level=0xLL".
 *
 * --bridge adds the projector bridge on a second pty (its path is the second
 * line on stdout; --bridge-link symlinks it) in front of a simulated DLPC350
 * whose flash holds SPEC ("IDX:DEPTH:SLOTS,..."); every projector pulse is its
 * TRIG_IN_1, and stdin lines control the simulation (bridge_posix.h). */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "trg/app.h"
#include "trg/board.h"
#include "trg/version.h"
#include "posix_board.h"
#include "bridge_posix.h"

static struct trg_app app;
static struct {
    int master;
    uint64_t t_origin_ns;
    struct posix_tx tx;
    bool running, have_edge;
    struct trg_edge edge;
    uint8_t level;
    bool projector_feedback;
    FILE *gpio_log;
    int32_t encoder;
} sim;

static volatile sig_atomic_t stop_requested;

static uint64_t mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

uint64_t board_time_us(void) { return (mono_ns() - sim.t_origin_ns) / 1000u; }

static void write_outputs(uint8_t set, uint8_t clear, uint64_t planned_us)
{
    uint8_t next = (uint8_t)((sim.level | set) & (uint8_t)~clear);
    if (sim.gpio_log && (set | clear)) {
        fprintf(sim.gpio_log, "%llu %llu set=0x%02x clear=0x%02x level=0x%02x\n",
                (unsigned long long)planned_us, (unsigned long long)board_time_us(), set,
                clear, next);
        fflush(sim.gpio_log);
    }
    sim.level = next;
}

void board_sequence_start(void)
{
    sim.running = true;
    sim.have_edge = trg_app_next_edge(&app, &sim.edge);
}

void board_sequence_stop(void)
{
    sim.running = false;
    sim.have_edge = false;
    if (sim.level) write_outputs(0, TRG_OUT_ALL, board_time_us());
}

size_t posix_tx_free(const struct posix_tx *tx) { return POSIX_TX_RING - tx->len; }

void posix_tx_write(struct posix_tx *tx, const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len && tx->len < POSIX_TX_RING; i++) {
        tx->buf[(tx->head + tx->len) % POSIX_TX_RING] = data[i];
        tx->len++;
    }
}

void posix_tx_flush(struct posix_tx *tx, int fd)
{
    while (tx->len) {
        size_t chunk = tx->len;
        if (tx->head + chunk > POSIX_TX_RING) chunk = POSIX_TX_RING - tx->head;
        ssize_t n = write(fd, &tx->buf[tx->head], chunk);
        if (n <= 0) return; /* EAGAIN: nobody reading; keep the bytes */
        tx->head = (tx->head + (size_t)n) % POSIX_TX_RING;
        tx->len -= (size_t)n;
    }
}

size_t board_tx_free(void) { return posix_tx_free(&sim.tx); }

void board_tx_write(const uint8_t *data, size_t len) { posix_tx_write(&sim.tx, data, len); }

int32_t board_encoder_position(void) { return sim.encoder; }

bool board_sim_input(uint8_t photo_eye, int32_t encoder_delta)
{
    sim.encoder = (int32_t)((uint32_t)sim.encoder + (uint32_t)encoder_delta);
    trg_app_photo_eye(&app, photo_eye, board_time_us());
    return true;
}

static void fire_due_edges(void)
{
    while (sim.running && sim.have_edge && board_time_us() >= sim.edge.at_us) {
        const struct trg_edge e = sim.edge;
        write_outputs(e.set, e.clear, e.at_us);
        bool go_on = trg_app_edge_fired(&app, &e);
        /* The simulated projector answers its trigger after the edge. */
        if (e.set & TRG_OUT_PROJECTOR) posix_bridge_projector_pulse(); /* its TRIG_IN_1 */
        if (sim.projector_feedback && (e.set & TRG_OUT_PROJECTOR)) trg_app_feedback_edge(&app);
        if (!go_on) {
            board_sequence_stop();
            return;
        }
        sim.have_edge = trg_app_next_edge(&app, &sim.edge);
    }
}

static void read_rx(void)
{
    uint8_t buf[256];
    for (;;) {
        ssize_t n = read(sim.master, buf, sizeof buf);
        if (n <= 0) return;
        for (ssize_t i = 0; i < n; i++) trg_app_rx_byte(&app, buf[i]);
    }
}

/* How long the main loop may sleep: until the next edge, briefly while a
 * debounce is pending, otherwise until input arrives (20 ms at most). */
static struct timespec wait_timeout(void)
{
    uint64_t us = 20000u;
    if (sim.running && sim.have_edge) {
        uint64_t now = board_time_us();
        uint64_t left = sim.edge.at_us > now ? sim.edge.at_us - now : 0u;
        if (left < us) us = left;
    }
    if (trg_app_busy_polling(&app) && us > 100u) us = 100u;
    if (posix_bridge_max_wait_us() < us) us = posix_bridge_max_wait_us();
    return (struct timespec){(time_t)(us / 1000000u), (long)(us % 1000000u) * 1000L};
}

int posix_open_pty(const char *link_path)
{
    int master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0) return -1;
    const char *slave_path = ptsname(master);
    if (!slave_path) return -1;
    /* Held open so the master never sees a hang-up between host sessions. */
    int slave = open(slave_path, O_RDWR | O_NOCTTY);
    if (slave < 0) return -1;
    struct termios tio;
    if (tcgetattr(slave, &tio) == 0) {
        cfmakeraw(&tio);
        tcsetattr(slave, TCSANOW, &tio);
    }
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    if (link_path) {
        unlink(link_path);
        if (symlink(slave_path, link_path) != 0) {
            fprintf(stderr, "packscan-trigger-posix: --link %s: %s\n", link_path,
                    strerror(errno));
            return -1;
        }
    }
    printf("%s\n", slave_path);
    fflush(stdout);
    return master;
}

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static int usage(void)
{
    fprintf(stderr, "usage: packscan-trigger-posix [--link PATH] [--gpio-log FILE] "
                    "[--no-projector-feedback] [--watch-stdin]\n"
                    "       [--bridge [--bridge-link PATH] [--flash IDX:DEPTH:SLOTS,...] "
                    "[--i2c-khz 100|400]]\n");
    return 2;
}

/* Control lines on stdin (bridge_posix.h), or discarded without a bridge.
 * False when the parent closed its end. */
static bool read_control(void)
{
    static char line[256];
    static size_t len;
    char buf[256];
    const ssize_t n = read(STDIN_FILENO, buf, sizeof buf);
    if (n <= 0) return false;
    for (ssize_t i = 0; i < n && posix_bridge_enabled(); i++) {
        if (buf[i] == '\n') {
            line[len] = '\0';
            posix_bridge_control(line);
            len = 0;
        } else if (len + 1u < sizeof line) {
            line[len++] = buf[i];
        }
    }
    return true;
}

int main(int argc, char **argv)
{
    const char *link_path = NULL;
    bool watch_stdin = false, bridge = false;
    struct posix_bridge_options bridge_options = {NULL, "", 100u};
    sim.projector_feedback = true;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--link") == 0 && i + 1 < argc) {
            link_path = argv[++i];
        } else if (strcmp(argv[i], "--gpio-log") == 0 && i + 1 < argc) {
            sim.gpio_log = fopen(argv[++i], "a");
            if (!sim.gpio_log) {
                fprintf(stderr, "packscan-trigger-posix: --gpio-log %s: %s\n", argv[i],
                        strerror(errno));
                return 1;
            }
        } else if (strcmp(argv[i], "--no-projector-feedback") == 0) {
            sim.projector_feedback = false;
        } else if (strcmp(argv[i], "--watch-stdin") == 0) {
            watch_stdin = true;
        } else if (strcmp(argv[i], "--bridge") == 0) {
            bridge = true;
        } else if (strcmp(argv[i], "--bridge-link") == 0 && i + 1 < argc) {
            bridge_options.link_path = argv[++i];
        } else if (strcmp(argv[i], "--flash") == 0 && i + 1 < argc) {
            bridge_options.flash_spec = argv[++i];
        } else if (strcmp(argv[i], "--i2c-khz") == 0 && i + 1 < argc) {
            const long khz = strtol(argv[++i], NULL, 10);
            if (khz != 100 && khz != 400) return usage();
            bridge_options.khz = (uint16_t)khz;
        } else {
            return usage();
        }
    }
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGPIPE, SIG_IGN);
    sim.t_origin_ns = mono_ns();
    sim.master = posix_open_pty(link_path);
    if (sim.master < 0) {
        fprintf(stderr, "packscan-trigger-posix: cannot create a pty: %s\n", strerror(errno));
        return 1;
    }
    /* The bridge's pty is the second line printed. */
    if (bridge && !posix_bridge_start(&bridge_options)) return 1;
    trg_app_init(&app,
                 &(struct trg_board_info){TRG_BOARD_POSIX, TRG_RESET_POWER_ON, 0, TRG_BUILD_ID},
                 0);
    while (!stop_requested) {
        struct pollfd pfd[3] = {
            {sim.master, (short)(POLLIN | (sim.tx.len ? POLLOUT : 0)), 0},
            {watch_stdin ? STDIN_FILENO : -1, POLLIN, 0},
            {posix_bridge_fd(), (short)(POLLIN | (posix_bridge_output_pending() ? POLLOUT : 0)), 0}};
        struct timespec timeout = wait_timeout();
        int rc = ppoll(pfd, 3, &timeout, NULL);
        if (rc < 0 && errno != EINTR) break;
        if (rc > 0 && (pfd[0].revents & POLLIN)) read_rx();
        if (rc > 0 && (pfd[1].revents & (POLLIN | POLLHUP)) && !read_control())
            break; /* the parent is gone */
        fire_due_edges();
        trg_app_poll(&app);
        posix_tx_flush(&sim.tx, sim.master);
        posix_bridge_service();
    }
    board_sequence_stop();
    posix_bridge_stop(bridge_options.link_path);
    if (link_path) unlink(link_path);
    return 0;
}
