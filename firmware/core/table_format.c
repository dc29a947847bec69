#include "table_format.h"

/* Each header field is read with the reader of its size: raw[] for u8, bq_le16, bq_le32. */
#define BQ_TABLE_FIELD_SIZE_IS(field, bytes) \
    _Static_assert(BQ_TABLE_HDR_##field##_SIZE == (bytes), "table_format.c reads " #field " as " #bytes " bytes")
BQ_TABLE_FIELD_SIZE_IS(MAGIC, 4u);
BQ_TABLE_FIELD_SIZE_IS(FORMAT_VERSION, 2u);
BQ_TABLE_FIELD_SIZE_IS(HEADER_BYTES, 2u);
BQ_TABLE_FIELD_SIZE_IS(SCHEMA_HASH, 4u);
BQ_TABLE_FIELD_SIZE_IS(PROFILE_HASH, 4u);
BQ_TABLE_FIELD_SIZE_IS(GENERATION, 4u);
BQ_TABLE_FIELD_SIZE_IS(CRC32, 4u);
BQ_TABLE_FIELD_SIZE_IS(EXPERIENCES, 1u);
BQ_TABLE_FIELD_SIZE_IS(PHASES, 1u);
BQ_TABLE_FIELD_SIZE_IS(STATES, 1u);
BQ_TABLE_FIELD_SIZE_IS(ACTIONS, 1u);
BQ_TABLE_FIELD_SIZE_IS(ELEMENTS, 1u);
BQ_TABLE_FIELD_SIZE_IS(KTL_STAGES, 1u);
BQ_TABLE_FIELD_SIZE_IS(FLAGS, 1u);

#define HDR_U8(raw, field) ((raw)[BQ_TABLE_HDR_##field##_OFFSET])
#define HDR_U16(raw, field) bq_le16((raw) + BQ_TABLE_HDR_##field##_OFFSET)
#define HDR_U32(raw, field) bq_le32((raw) + BQ_TABLE_HDR_##field##_OFFSET)

bool bq_table_header_parse(const uint8_t raw[BQ_TABLE_HEADER_BYTES], uint32_t length,
                           bq_table_header_t *out)
{
    const uint8_t experiences = HDR_U8(raw, EXPERIENCES), stages = HDR_U8(raw, KTL_STAGES),
                  flags = HDR_U8(raw, FLAGS);
    const bool ktl = (flags & BQ_TABLE_FLAG_KTL) != 0u;
    const bool fixed_ok = HDR_U32(raw, MAGIC) == BQ_TABLE_MAGIC && HDR_U16(raw, FORMAT_VERSION) == BQ_TABLE_FORMAT_VERSION &&
                          HDR_U16(raw, HEADER_BYTES) == BQ_TABLE_HEADER_BYTES &&
                          HDR_U32(raw, SCHEMA_HASH) == BQ_SCHEMA_HASH && HDR_U32(raw, PROFILE_HASH) == BQ_PROFILE_HASH &&
                          HDR_U32(raw, GENERATION) != 0u;
    const bool dims_ok = HDR_U8(raw, PHASES) == BQ_TABLE_PHASES && HDR_U8(raw, STATES) == BQ_TABLE_STATES &&
                         HDR_U8(raw, ACTIONS) == BQ_TABLE_ACTIONS && HDR_U8(raw, ELEMENTS) == BQ_TABLE_ELEMENTS;
    /* DAQ/CAQ: one experience, no KTL section; KTL: one stage per seesaw stage. */
    const bool ktl_ok = ktl ? (stages == BQ_TABLE_KTL_STAGES && experiences >= 1u &&
                               experiences <= BQ_TABLE_MAX_EXPERIENCES)
                            : (stages == 0u && experiences == 1u);
    const bool flags_ok = (flags & (uint8_t)~BQ_TABLE_FLAG_KTL) == 0u;
    if (!fixed_ok || !dims_ok || !ktl_ok || !flags_ok || length != BQ_TABLE_BYTES(experiences, stages)) {
        return false;
    }
    out->generation = HDR_U32(raw, GENERATION);
    out->crc32 = HDR_U32(raw, CRC32);
    out->experiences = experiences;
    out->ktl_stages = stages;
    return true;
}
