/* Shared pieces of the posix board: its pseudo-terminals and transmit rings. */
#ifndef POSIX_BOARD_H
#define POSIX_BOARD_H
#include <stddef.h>
#include <stdint.h>

#define POSIX_TX_RING 4096u

struct posix_tx {
    uint8_t buf[POSIX_TX_RING];
    size_t head, len;
};

size_t posix_tx_free(const struct posix_tx *tx);
/* Queues what fits (callers check posix_tx_free first). */
void posix_tx_write(struct posix_tx *tx, const uint8_t *data, size_t len);
/* Writes queued bytes to fd until it would block. */
void posix_tx_flush(struct posix_tx *tx, int fd);

/* A raw, non-blocking pty master whose slave is held open; prints the slave's
 * path as one stdout line and, with link_path, symlinks it there.  -1 on failure. */
int posix_open_pty(const char *link_path);

#endif
