#include "link.h"

#include <string.h>

void bq_link_init(bq_link_t *link, bq_link_on_frame_t on_frame, void *ctx)
{
    memset(link, 0, sizeof *link);
    bq_parser_init(&link->parser);
    link->on_frame = on_frame;
    link->on_frame_ctx = ctx;
}

void bq_link_send(bq_link_t *link, const bq_hal_t *hal, uint8_t seq, uint8_t msg_id, const uint8_t *payload,
                  size_t len)
{
    const size_t n = bq_frame_encode(seq, msg_id, payload, (uint8_t)len, link->tx);
    if (n > 0u) { /* 0 only for an oversize payload or unknown id: a firmware bug, never sent */
        hal->host_write(hal->ctx, link->tx, n);
    }
}

void bq_link_reply_error(bq_link_t *link, const bq_hal_t *hal, uint8_t seq, uint8_t code, uint8_t about_id,
                         uint32_t detail)
{
    const bq_msg_error_t msg = {.code = code, .about_id = about_id, .detail = detail};
    uint8_t payload[BQ_ERROR_MAX_SIZE];
    bq_link_send(link, hal, seq, BQ_MSG_ERROR, payload, bq_pack_error(&msg, payload));
}

void bq_link_send_error(bq_link_t *link, const bq_hal_t *hal, uint8_t code, uint8_t about_id, uint32_t detail)
{
    bq_link_reply_error(link, hal, link->tx_seq++, code, about_id, detail);
}

uint32_t bq_link_rx_frames(const bq_link_t *link) { return link->parser.frames_ok; }

uint32_t bq_link_rx_errors(const bq_link_t *link)
{
    const bq_parser_t *p = &link->parser;
    return p->bad_crc + p->bad_cobs + p->bad_length + p->oversize + p->unknown_id + p->bad_version;
}

void bq_link_rx(bq_link_t *link, const bq_hal_t *hal, const uint8_t *bytes, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        const bq_parse_result_t res = bq_parser_feed(&link->parser, bytes[i]);
        if (res == BQ_PARSE_OK) {
            link->on_frame(link->on_frame_ctx, &link->parser.frame);
        } else if (res == BQ_PARSE_BAD_VERSION) {
            bq_link_reply_error(link, hal, 0u, BQ_ERR_BAD_VERSION, 0u, 0u); /* seq 0: the header is not trusted */
        } else if (res == BQ_PARSE_UNKNOWN_ID) {
            bq_link_reply_error(link, hal, 0u, BQ_ERR_UNKNOWN_MESSAGE, 0u, 0u);
        }
        /* Bad CRC, COBS or length: dropped silently (noise, or a peer of another schema,
         * which learns that from HELLO/INFO); counted for PONG. */
    }
}
