/* The shared vectors of protocol/vectors/ (written from protocol/bipedq_core/chain.py) against the
 * firmware's ZMP, state and policy: parity, bit for bit. */
#include <cjson/cJSON.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "policy.h"
#include "state.h"
#include "tests.h"
#include "zmp.h"

static cJSON *load_vector(const char *name)
{
    char path[512];
    snprintf(path, sizeof path, "%s/%s", bq_test_vectors_dir, name);
    char *text = bq_test_read_file(path);
    CHECK(text != NULL);
    cJSON *doc = text != NULL ? cJSON_Parse(text) : NULL;
    free(text);
    CHECK(doc != NULL);
    return doc;
}

static int item_int(const cJSON *obj, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    CHECK(cJSON_IsNumber(v));
    return cJSON_IsNumber(v) ? v->valueint : 0;
}

/* Copies a JSON array of n integers. */
static void int_array(const cJSON *obj, const char *key, int32_t *out, int n)
{
    const cJSON *arr = cJSON_GetObjectItemCaseSensitive(obj, key);
    CHECK(cJSON_IsArray(arr) && cJSON_GetArraySize(arr) == n);
    for (int i = 0; i < n; i++) {
        const cJSON *v = cJSON_GetArrayItem(arr, i);
        out[i] = cJSON_IsNumber(v) ? v->valueint : 0;
    }
}

static void zmp_cases(void)
{
    cJSON *doc = load_vector("zmp.json");
    const cJSON *c;
    int n = 0;
    cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(doc, "cases")) {
        int32_t f[4], expected[2];
        int_array(c, "f_mN", f, 4);
        const uint16_t force[4] = {(uint16_t)f[0], (uint16_t)f[1], (uint16_t)f[2], (uint16_t)f[3]};
        bq_zmp_t zmp = {0, 0};
        const bool loaded = bq_zmp_dmm_sized(force, item_int(c, "width_dmm"), item_int(c, "length_dmm"), &zmp);
        const cJSON *want = cJSON_GetObjectItemCaseSensitive(c, "zmp_dmm");
        CHECK_EQ(loaded, !cJSON_IsNull(want));
        if (loaded && !cJSON_IsNull(want)) {
            int_array(c, "zmp_dmm", expected, 2);
            CHECK_EQ(zmp.x_dmm, expected[0]);
            CHECK_EQ(zmp.y_dmm, expected[1]);
        }
        n++;
    }
    CHECK(n >= 10);
    cJSON_Delete(doc);
}

static void state_cases(void)
{
    cJSON *doc = load_vector("state.json");
    const cJSON *c;
    int n = 0;
    cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(doc, "grid")) {
        int32_t zmp[2];
        int_array(c, "zmp_dmm", zmp, 2);
        CHECK_EQ(bq_grid_state(zmp[0], zmp[1]), item_int(c, "state"));
        n++;
    }
    cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(doc, "perceive")) {
        int32_t forces[8], pitch[2], roll[2], zmp[2];
        int_array(c, "forces_mN", forces, 8);
        int_array(c, "pitch_cdeg", pitch, 2);
        int_array(c, "roll_cdeg", roll, 2);
        int_array(c, "zmp_dmm", zmp, 2);
        bq_sensors_t s;
        memset(&s, 0, sizeof s);
        for (int i = 0; i < 8; i++) {
            s.force_mN[i] = (uint16_t)forces[i];
        }
        for (int i = 0; i < 2; i++) {
            s.pitch_cdeg[i] = (int16_t)pitch[i];
            s.roll_cdeg[i] = (int16_t)roll[i];
        }
        bq_perception_t p;
        bq_perceive(&s, &p);
        CHECK_EQ(p.support_foot, item_int(c, "support_foot"));
        CHECK_EQ(p.state, item_int(c, "state"));
        CHECK_EQ(p.zmp.x_dmm, zmp[0]);
        CHECK_EQ(p.zmp.y_dmm, zmp[1]);
        CHECK_EQ(p.fallen, cJSON_IsTrue(cJSON_GetObjectItemCaseSensitive(c, "fallen")));
        n++;
    }
    CHECK(n >= 20);
    cJSON_Delete(doc);
}

static void policy_cases(void)
{
    cJSON *doc = load_vector("policy.json");
    const cJSON *c;
    int n = 0;
    cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(doc, "greedy")) {
        int32_t q[16];
        uint8_t row[32];
        int_array(c, "q", q, 16);
        for (int a = 0; a < 16; a++) {
            row[2 * a] = (uint8_t)(q[a] & 0xFF);
            row[2 * a + 1] = (uint8_t)((q[a] >> 8) & 0xFF);
        }
        CHECK_EQ(bq_greedy_action_le(row), item_int(c, "action"));
        n++;
    }
    cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(doc, "goals")) {
        int32_t bias[7], pose32[18], theta_want[7], goals_want[18], theta[7];
        int_array(c, "bias_mean_cdeg", bias, 7);
        int_array(c, "pose", pose32, 18);
        int_array(c, "theta_cdeg", theta_want, 7);
        int_array(c, "goals", goals_want, 18);
        int16_t bias16[7];
        uint16_t pose[18], goals[18];
        for (int i = 0; i < 7; i++) {
            bias16[i] = (int16_t)bias[i];
        }
        for (int j = 0; j < 18; j++) {
            pose[j] = (uint16_t)pose32[j];
        }
        bq_element_angles((uint8_t)item_int(c, "action"), bias16, theta);
        for (int i = 0; i < 7; i++) {
            CHECK_EQ(theta[i], theta_want[i]);
        }
        bq_goal_positions(pose, theta, goals);
        for (int j = 0; j < 18; j++) {
            CHECK_EQ(goals[j], goals_want[j]);
        }
        n++;
    }
    CHECK(n >= 10);
    cJSON_Delete(doc);
}

/* Values the vectors do not cover. */
static void rounding_and_stages(void)
{
    CHECK_EQ(bq_div_round(15000, 30000), 1);   /* half away from zero */
    CHECK_EQ(bq_div_round(-15000, 30000), -1);
    CHECK_EQ(bq_div_round(14999, 30000), 0);
    CHECK_EQ(bq_div_round(-14999, 30000), 0);
    CHECK_EQ(bq_seesaw_stage(151), 0);
    CHECK_EQ(bq_seesaw_stage(150), 1);
    CHECK_EQ(bq_seesaw_stage(-150), 1);
    CHECK_EQ(bq_seesaw_stage(-151), 2);
    const uint16_t sat[4] = {65535u, 0, 0, 0}, ok[4] = {65534u, 100, 100, 100};
    CHECK(bq_foot_saturated(sat, 0));
    CHECK(!bq_foot_saturated(ok, 0));
    CHECK(bq_foot_saturated(ok, 0x01));
}

void test_vectors(void)
{
    zmp_cases();
    state_cases();
    policy_cases();
    rounding_and_stages();
}
