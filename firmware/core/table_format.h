/* The policy table file (docs/architecture.md "The table file"), as the firmware reads it in
 * place from flash. Little-endian; written by host/bipedq/tablefile.py. The layout (header
 * offsets, sections, sizes from the robot profile) is protocol/table_format.toml, generated
 * into gen/bq_table_layout.h; this file holds what the firmware does with it. */
#ifndef BQ_TABLE_FORMAT_H
#define BQ_TABLE_FORMAT_H

#include <stdbool.h>
#include <stdint.h>

#include "gen/bq_messages.h"
#include "gen/bq_profile.h"
#include "gen/bq_table_layout.h"

#define BQ_TABLE_MAX_EXPERIENCES 3u /* flat, uphill, downhill: the most a KTL table the firmware takes holds */

/* policy.c reads Q, Bm and KTL_Q entries as little-endian i16 (bq_le16, 2 bytes a step), and
 * finds an experience's Q at its start and its Bm right after Q. */
_Static_assert(BQ_TABLE_Q_ENTRY_BYTES == 2u && BQ_TABLE_BIAS_MEAN_ENTRY_BYTES == 2u &&
                   BQ_TABLE_KTL_Q_ENTRY_BYTES == 2u,
               "policy.c reads table entries as i16");
_Static_assert(BQ_TABLE_Q_OFFSET == 0u && BQ_TABLE_BIAS_MEAN_OFFSET == BQ_TABLE_Q_BYTES,
               "policy.c finds Q at an experience's start and Bm right after it");
_Static_assert(BQ_TABLE_STATES == BQ_STATE_STATE_COUNT, "policy.c indexes Q rows by the profile's states");

/* The header fields the firmware uses. */
typedef struct {
    uint32_t generation;
    uint32_t crc32;
    uint8_t experiences;
    uint8_t ktl_stages;
} bq_table_header_t;

_Static_assert(sizeof(((bq_table_header_t *)0)->generation) == BQ_TABLE_HDR_GENERATION_SIZE &&
                   sizeof(((bq_table_header_t *)0)->crc32) == BQ_TABLE_HDR_CRC32_SIZE &&
                   sizeof(((bq_table_header_t *)0)->experiences) == BQ_TABLE_HDR_EXPERIENCES_SIZE &&
                   sizeof(((bq_table_header_t *)0)->ktl_stages) == BQ_TABLE_HDR_KTL_STAGES_SIZE,
               "bq_table_header_t holds each field at its size in the file");

/* Checks a raw 32-byte header: magic, format, header size, schema and profile hashes,
 * dimensions (phases, states, actions, elements, E, S, flags) and that length matches them.
 * Fills *out on success. */
BQ_CHECK bool bq_table_header_parse(const uint8_t raw[BQ_TABLE_HEADER_BYTES], uint32_t length,
                                    bq_table_header_t *out);

static inline uint16_t bq_le16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t bq_le32(const uint8_t *p)
{
    return (uint32_t)bq_le16(p) | ((uint32_t)bq_le16(p + 2) << 16);
}

#endif /* BQ_TABLE_FORMAT_H */
