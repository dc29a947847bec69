/* The host link alone (a transport handing checked frames to its callback), then end to end
 * over frames through the robot: every request and its answer. */
#include <string.h>

#include "check.h"
#include "fake_robot.h"
#include "table_format.h"
#include "tests.h"

static fake_robot_t fake;
static bq_robot_t robot;
static bq_frame_t frames[FAKE_MAX_FRAMES];
static uint8_t table[BQ_TABLE_BYTES(1, 0)];

/* Sends one request and returns the single reply (NULL, and a failed check, otherwise). */
static const bq_frame_t *ask(uint8_t seq, uint8_t msg_id, const uint8_t *payload, size_t len)
{
    fake_send(&robot, seq, msg_id, payload, len);
    const size_t n = fake_take_frames(&fake, frames, FAKE_MAX_FRAMES);
    CHECK_EQ(n, 1);
    if (n != 1u) {
        return NULL;
    }
    CHECK_EQ(frames[0].seq, seq); /* replies echo the request's seq */
    return &frames[0];
}

static bq_msg_error_t ask_error(uint8_t msg_id, const uint8_t *payload, size_t len)
{
    bq_msg_error_t e = {0};
    const bq_frame_t *f = ask(9, msg_id, payload, len);
    CHECK(f != NULL && f->msg_id == BQ_MSG_ERROR);
    if (f != NULL && f->msg_id == BQ_MSG_ERROR) {
        CHECK(bq_unpack_error(f->payload, f->len, &e));
    }
    return e;
}

static bq_msg_table_ack_t ask_ack(uint8_t msg_id, const uint8_t *payload, size_t len)
{
    bq_msg_table_ack_t a = {0};
    const bq_frame_t *f = ask(4, msg_id, payload, len);
    CHECK(f != NULL && f->msg_id == BQ_MSG_TABLE_ACK);
    if (f != NULL && f->msg_id == BQ_MSG_TABLE_ACK) {
        CHECK(bq_unpack_table_ack(f->payload, f->len, &a));
    }
    return a;
}

static bq_msg_table_ack_t send_chunk(uint32_t offset, uint32_t n)
{
    uint8_t payload[BQ_MAX_PAYLOAD];
    bq_msg_table_chunk_t c = {.table_id = 1, .offset = offset, .data_len = (uint8_t)n};
    memcpy(c.data, &table[offset], n);
    return ask_ack(BQ_MSG_TABLE_CHUNK, payload, bq_pack_table_chunk(&c, payload));
}

/* What the link handed to its callback. */
typedef struct {
    uint32_t calls;
    uint8_t seq[4], msg_id[4];
} frame_log_t;

static void log_frame(void *ctx, const bq_frame_t *frame)
{
    frame_log_t *log = ctx;
    if (log->calls < 4u) {
        log->seq[log->calls] = frame->seq;
        log->msg_id[log->calls] = frame->msg_id;
    }
    log->calls++;
}

static void transport_only(void)
{
    static bq_link_t link;
    frame_log_t log = {0};
    bq_link_init(&link, log_frame, &log);
    fake.host_len = 0;

    uint8_t wire[3u * BQ_FRAME_MAX_WIRE];
    size_t n = bq_frame_encode(1, BQ_MSG_HELLO, NULL, 0, wire);
    const uint8_t bad_crc[6] = {BQ_PROTOCOL_VERSION, 2, BQ_MSG_HELLO, 0, 0x12, 0x34};
    n += bq_cobs_encode(bad_crc, sizeof bad_crc, &wire[n]);
    wire[n++] = 0;
    uint8_t payload[BQ_MAX_PAYLOAD];
    const bq_msg_ping_t ping = {.token = 5};
    n += bq_frame_encode(3, BQ_MSG_PING, payload, (uint8_t)bq_pack_ping(&ping, payload), &wire[n]);
    bq_link_rx(&link, &fake.hal, wire, n);

    CHECK_EQ(log.calls, 2); /* the checked frames, in order; the bad CRC never reaches it */
    CHECK_EQ(log.seq[0], 1);
    CHECK_EQ(log.msg_id[0], BQ_MSG_HELLO);
    CHECK_EQ(log.seq[1], 3);
    CHECK_EQ(log.msg_id[1], BQ_MSG_PING);
    CHECK_EQ(fake.host_len, 0); /* answering is the callback's business */
    CHECK_EQ(bq_link_rx_frames(&link), 2);
    CHECK_EQ(bq_link_rx_errors(&link), 1);
}

static void hello_ping_and_errors(void)
{
    const bq_frame_t *f = ask(7, BQ_MSG_HELLO, NULL, 0);
    bq_msg_info_t info;
    CHECK(f != NULL && f->msg_id == BQ_MSG_INFO && bq_unpack_info(f->payload, f->len, &info));
    CHECK_EQ(info.schema_hash, BQ_SCHEMA_HASH);
    CHECK_EQ(info.profile_hash, BQ_PROFILE_HASH);
    CHECK_EQ(info.board, BQ_BOARD_NATIVE);
    CHECK_EQ(info.table_capacity, robot.store.capacity);
    CHECK(info.table_capacity >= BQ_TABLE_BYTES(3, 3));
    CHECK_EQ(info.active_generation, 0);
    CHECK_EQ(info.max_payload, BQ_MAX_PAYLOAD);

    const uint8_t garbage[5] = {0x11, 0x22, 0x33, 0x44, 0x00};
    bq_robot_host_rx(&robot, garbage, sizeof garbage);
    uint8_t payload[BQ_MAX_PAYLOAD];
    const bq_msg_ping_t ping = {.token = 0xC0FFEE01u};
    f = ask(8, BQ_MSG_PING, payload, bq_pack_ping(&ping, payload));
    bq_msg_pong_t pong;
    CHECK(f != NULL && f->msg_id == BQ_MSG_PONG && bq_unpack_pong(f->payload, f->len, &pong));
    CHECK_EQ(pong.token, 0xC0FFEE01u);
    CHECK_EQ(pong.rx_frames, 2);  /* hello, ping */
    CHECK_EQ(pong.rx_errors, 1);  /* the garbage */

    bq_msg_error_t e = ask_error(BQ_MSG_PING, payload, 3);
    CHECK_EQ(e.code, BQ_ERR_BAD_LENGTH);
    CHECK_EQ(e.about_id, BQ_MSG_PING);
    e = ask_error(BQ_MSG_INFO, payload, 0); /* a robot -> host message */
    CHECK_EQ(e.code, BQ_ERR_UNKNOWN_MESSAGE);

    /* A frame of protocol version 2: ERROR bad_version, seq 0 (the header is not trusted). */
    const uint8_t raw[6] = {2, 5, BQ_MSG_PING, 0, 0x12, 0x34};
    uint8_t wire[16];
    size_t n = bq_cobs_encode(raw, sizeof raw, wire);
    wire[n++] = 0;
    bq_robot_host_rx(&robot, wire, n);
    CHECK_EQ(fake_take_frames(&fake, frames, FAKE_MAX_FRAMES), 1);
    CHECK(frames[0].msg_id == BQ_MSG_ERROR && bq_unpack_error(frames[0].payload, frames[0].len, &e));
    CHECK_EQ(e.code, BQ_ERR_BAD_VERSION);
    CHECK_EQ(frames[0].seq, 0);
}

static void modes(void)
{
    uint8_t payload[4];
    bq_msg_set_mode_t m = {.mode = BQ_MODE_WALK};
    bq_msg_error_t e = ask_error(BQ_MSG_SET_MODE, payload, bq_pack_set_mode(&m, payload));
    CHECK_EQ(e.code, BQ_ERR_NO_TABLE);
    CHECK_EQ(e.about_id, BQ_MSG_SET_MODE);
    m.mode = 42;
    e = ask_error(BQ_MSG_SET_MODE, payload, bq_pack_set_mode(&m, payload));
    CHECK_EQ(e.code, BQ_ERR_BAD_MODE);
    m.mode = BQ_MODE_STAND;
    const bq_frame_t *f = ask(3, BQ_MSG_SET_MODE, payload, bq_pack_set_mode(&m, payload));
    bq_msg_mode_state_t ms;
    CHECK(f != NULL && f->msg_id == BQ_MSG_MODE_STATE && bq_unpack_mode_state(f->payload, f->len, &ms));
    CHECK_EQ(ms.mode, BQ_MODE_STAND);
    m.mode = BQ_MODE_IDLE;
    f = ask(3, BQ_MSG_SET_MODE, payload, bq_pack_set_mode(&m, payload));
    CHECK(f != NULL && f->msg_id == BQ_MSG_MODE_STATE);
}

static void table_transfer(void)
{
    uint8_t payload[BQ_MAX_PAYLOAD];
    const uint32_t len = bq_test_make_table(table, 1, 0, 4, 9);
    const uint32_t crc = bq_crc32(table, len);
    bq_msg_table_read_t rd = {.source = BQ_TABLE_READ_SOURCE_PENDING, .offset = 0, .length = 16};
    CHECK_EQ(ask_error(BQ_MSG_TABLE_READ, payload, bq_pack_table_read(&rd, payload)).code, BQ_ERR_NO_TRANSFER);

    const bq_msg_table_begin_t begin = {.table_id = 1, .length = len, .crc32 = crc, .generation = 4};
    bq_msg_table_ack_t a = ask_ack(BQ_MSG_TABLE_BEGIN, payload, bq_pack_table_begin(&begin, payload));
    CHECK_EQ(a.status, BQ_ERR_OK);
    CHECK_EQ(a.next_offset, 0);
    a = send_chunk(0, 128);
    CHECK_EQ(a.next_offset, 128);
    a = send_chunk(0, 128); /* duplicate */
    CHECK_EQ(a.status, BQ_ERR_OK);
    CHECK_EQ(a.next_offset, 128);
    a = send_chunk(512, 128); /* gap */
    CHECK_EQ(a.status, BQ_ERR_OK);
    CHECK_EQ(a.next_offset, 128);

    const bq_frame_t *f = ask(5, BQ_MSG_TABLE_STATUS_REQUEST, NULL, 0);
    bq_msg_table_status_t st;
    CHECK(f != NULL && f->msg_id == BQ_MSG_TABLE_STATUS && bq_unpack_table_status(f->payload, f->len, &st));
    CHECK_EQ(st.state, BQ_TABLE_STATE_RECEIVING);
    CHECK_EQ(st.pending_generation, 4);
    CHECK_EQ(st.pending_length, len);
    CHECK_EQ(st.pending_crc32, crc);
    CHECK_EQ(st.next_offset, 128);
    CHECK_EQ(st.active_generation, 0);

    /* The pending bytes read back. */
    f = ask(6, BQ_MSG_TABLE_READ, payload, bq_pack_table_read(&rd, payload));
    bq_msg_table_data_t data;
    CHECK(f != NULL && f->msg_id == BQ_MSG_TABLE_DATA && bq_unpack_table_data(f->payload, f->len, &data));
    CHECK_EQ(data.data_len, 16);
    CHECK(memcmp(data.data, table, 16) == 0);

    const bq_msg_table_commit_t commit = {.table_id = 1, .crc32 = crc};
    a = ask_ack(BQ_MSG_TABLE_COMMIT, payload, bq_pack_table_commit(&commit, payload));
    CHECK_EQ(a.status, BQ_ERR_INCOMPLETE);
    for (uint32_t off = 128; off < len; off += 128u) {
        a = send_chunk(off, len - off < 128u ? len - off : 128u);
        CHECK_EQ(a.status, BQ_ERR_OK);
    }
    CHECK_EQ(a.next_offset, len);
    a = ask_ack(BQ_MSG_TABLE_COMMIT, payload, bq_pack_table_commit(&commit, payload));
    CHECK_EQ(a.status, BQ_ERR_OK);
    CHECK_EQ(a.active_generation, 4);
    bq_robot_cycle(&robot); /* the switch, at a cycle boundary */
    fake.host_len = 0;

    rd = (bq_msg_table_read_t){.source = BQ_TABLE_READ_SOURCE_ACTIVE, .offset = len - 10u, .length = 10};
    f = ask(6, BQ_MSG_TABLE_READ, payload, bq_pack_table_read(&rd, payload));
    CHECK(f != NULL && f->msg_id == BQ_MSG_TABLE_DATA && bq_unpack_table_data(f->payload, f->len, &data));
    CHECK(memcmp(data.data, &table[len - 10u], 10) == 0);
    rd.length = 11;
    CHECK_EQ(ask_error(BQ_MSG_TABLE_READ, payload, bq_pack_table_read(&rd, payload)).code, BQ_ERR_BAD_OFFSET);
    rd.length = 129;
    CHECK_EQ(ask_error(BQ_MSG_TABLE_READ, payload, bq_pack_table_read(&rd, payload)).code, BQ_ERR_BAD_LENGTH);

    a = ask_ack(BQ_MSG_TABLE_BEGIN, payload, bq_pack_table_begin(&begin, payload));
    CHECK_EQ(a.status, BQ_ERR_STALE_GENERATION);
    const bq_msg_table_abort_t abort_msg = {.table_id = 1};
    a = ask_ack(BQ_MSG_TABLE_ABORT, payload, bq_pack_table_abort(&abort_msg, payload));
    CHECK_EQ(a.status, BQ_ERR_OK);
    CHECK_EQ(a.active_generation, 4);

    f = ask(7, BQ_MSG_HELLO, NULL, 0);
    bq_msg_info_t info;
    CHECK(f != NULL && bq_unpack_info(f->payload, f->len, &info));
    CHECK_EQ(info.active_generation, 4);
    CHECK_EQ(info.active_crc32, crc);
}

void test_link(void)
{
    fake_robot_init(&fake, 160u * 1024u, 1024u, 2u);
    fake_robot_stand(&fake);
    transport_only();
    bq_robot_init(&robot, &fake.hal);
    hello_ping_and_errors();
    modes();
    table_transfer();
}
