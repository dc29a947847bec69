/* The host link, a transport: received bytes -> frames (frame.h's parser) -> one callback per
 * frame; frames out through hal->host_write. It does not know what a frame asks for: the
 * callback set at init does (the robot wires requests.h's bq_requests_on_frame). Replies echo
 * the request's seq; unsolicited frames (TELEMETRY, fault ERRORs) carry the link's own counter. */
#ifndef BQ_LINK_H
#define BQ_LINK_H

#include <stddef.h>
#include <stdint.h>

#include "frame.h"
#include "hal.h"

/* Chunks the host may keep in flight: each one is handled as soon as its delimiter arrives,
 * so this is what the board's receive buffer must hold while a chunk is programmed. */
#ifndef BQ_LINK_RX_WINDOW
#define BQ_LINK_RX_WINDOW 2u
#endif

/* Called from bq_link_rx once per frame that passed every check of the parser (COBS, length,
 * version, known id, CRC), in arrival order, with the ctx given to bq_link_init. The frame and
 * its payload belong to the parser and are valid only during the call. The callback may send
 * on the same link (bq_link_send encodes into the link's tx buffer, not the frame); it must
 * not call bq_link_rx. Frames that fail a check never reach it. */
typedef void (*bq_link_on_frame_t)(void *ctx, const bq_frame_t *frame);

typedef struct {
    bq_parser_t parser;
    uint8_t tx[BQ_FRAME_MAX_WIRE];
    uint8_t tx_seq;                /* seq of unsolicited frames */
    bq_link_on_frame_t on_frame;   /* never NULL after bq_link_init */
    void *on_frame_ctx;
} bq_link_t;

/* on_frame must not be NULL; ctx is handed to it unchanged (it may be NULL). */
void bq_link_init(bq_link_t *link, bq_link_on_frame_t on_frame, void *ctx);
/* Encodes and writes one frame. */
void bq_link_send(bq_link_t *link, const bq_hal_t *hal, uint8_t seq, uint8_t msg_id, const uint8_t *payload,
                  size_t len);
/* An ERROR answering the request of that seq (about_id: its msg_id, or 0). */
void bq_link_reply_error(bq_link_t *link, const bq_hal_t *hal, uint8_t seq, uint8_t code, uint8_t about_id,
                         uint32_t detail);
/* An unsolicited ERROR (a fault), on the link's own counter. */
void bq_link_send_error(bq_link_t *link, const bq_hal_t *hal, uint8_t code, uint8_t about_id, uint32_t detail);
/* Feeds received bytes: every complete, checked frame goes to on_frame at once. A frame of
 * another protocol version or an unknown id is answered here (ERROR, seq 0); one with a bad
 * CRC, COBS or length is dropped. */
void bq_link_rx(bq_link_t *link, const bq_hal_t *hal, const uint8_t *bytes, size_t n);
/* Frames that passed the parser's checks. */
uint32_t bq_link_rx_frames(const bq_link_t *link);
/* Frames dropped by the parser (bad CRC, COBS, length, version, unknown id, oversize). */
uint32_t bq_link_rx_errors(const bq_link_t *link);

#endif /* BQ_LINK_H */
