/* perfect memory: familiarity = -min_i SSD(x, v_i) over the ${n_stored} stored views (thesis eq. 1), in double.
 *
 * The window step ranks the views in float32 first, two windows at a time against blocks of 16 views
 * (then 4, then 1): the views are stored value-major (value j of every view, then value j + 1), so the
 * inner loop runs across views (one sequential sum per view, in four-lane vectors on SSE and NEON, which
 * reassociate nothing) and each block is read once per pair. float32 views are ranked by
 * |x|^2 - 2 x.v + |v|^2 (a multiply and an add per value, not a subtraction, a multiply and an add;
 * |v|^2 in double from the model), uint8 views by the SSD of the query's codes. Then the exact double SSD
 * of every view the float32 sums cannot tell from the best, by their error bound (Higham's gamma_n, and
 * the rounding of the query's codes for uint8 views): the result is the double minimum of the full double
 * loop, to the last bit. */

/* The exact SSD of view i, in double, in index order. */
static double ssd_exact(const float *vector, int i)
{
    double ssd = 0.0;
    int j;
    for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) {
        double d = (double)vector[j] - STORED(i, j);
        ssd += d * d;
    }
    return ssd;
}

double ${P}_familiarity(const float *vector)
{
    double best = HUGE_VAL;
    int i;
    for (i = 0; i < ${P_UP}_N_STORED; i++) {
        double ssd = ssd_exact(vector, i);
        if (ssd < best) best = ssd;
    }
    return 0.0 - best;
}

static double exact_familiarity(const float *vector, void *scratch)
{
    (void)scratch;
    return ${P}_familiarity(vector);
}

#if STORED_UINT8
/* The float32 SSDs of two queries x, y to views [i0, i0 + 16) into sx, sy: four lanes of four views,
 * each view's sum in value order (the views' values read once for both). */
static void ssd32_16(const float *x, const float *y, int i0, float *sx, float *sy)
{
    const unsigned char *v = STORED_ + i0;
    f4 a0 = f4_set(0.0f), a1 = a0, a2 = a0, a3 = a0, b0 = a0, b1 = a0, b2 = a0, b3 = a0;
    int j;
    for (j = 0; j < ${P_UP}_VECTOR_LEN; j++, v += ${P_UP}_N_STORED) {
        f4 xj = f4_set(x[j]), yj = f4_set(y[j]), v0 = f4_load_u8(v), v1 = f4_load_u8(v + 4), v2 = f4_load_u8(v + 8),
           v3 = f4_load_u8(v + 12), d;
        d = F4_SUB(xj, v0); a0 = F4_ADD(a0, F4_MUL(d, d));
        d = F4_SUB(xj, v1); a1 = F4_ADD(a1, F4_MUL(d, d));
        d = F4_SUB(xj, v2); a2 = F4_ADD(a2, F4_MUL(d, d));
        d = F4_SUB(xj, v3); a3 = F4_ADD(a3, F4_MUL(d, d));
        d = F4_SUB(yj, v0); b0 = F4_ADD(b0, F4_MUL(d, d));
        d = F4_SUB(yj, v1); b1 = F4_ADD(b1, F4_MUL(d, d));
        d = F4_SUB(yj, v2); b2 = F4_ADD(b2, F4_MUL(d, d));
        d = F4_SUB(yj, v3); b3 = F4_ADD(b3, F4_MUL(d, d));
    }
    f4_store(sx + i0, a0); f4_store(sx + i0 + 4, a1); f4_store(sx + i0 + 8, a2); f4_store(sx + i0 + 12, a3);
    f4_store(sy + i0, b0); f4_store(sy + i0 + 4, b1); f4_store(sy + i0 + 8, b2); f4_store(sy + i0 + 12, b3);
}

/* The same for views [i0, i0 + 4). */
static MAYBE_UNUSED void ssd32_4(const float *x, const float *y, int i0, float *sx, float *sy)
{
    const unsigned char *v = STORED_ + i0;
    f4 a = f4_set(0.0f), b = a;
    int j;
    for (j = 0; j < ${P_UP}_VECTOR_LEN; j++, v += ${P_UP}_N_STORED) {
        f4 w = f4_load_u8(v), d = F4_SUB(f4_set(x[j]), w);
        a = F4_ADD(a, F4_MUL(d, d));
        d = F4_SUB(f4_set(y[j]), w);
        b = F4_ADD(b, F4_MUL(d, d));
    }
    f4_store(sx + i0, a);
    f4_store(sy + i0, b);
}

/* The same for view i alone. */
static MAYBE_UNUSED float ssd32_1(const float *x, int i)
{
    float acc = 0.0f;
    int j;
    for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) {
        float d = x[j] - (float)STORED_[(size_t)j * ${P_UP}_N_STORED + (size_t)i];
        acc += d * d;
    }
    return acc;
}

#define RANK32_16 ssd32_16
#define RANK32_4 ssd32_4
#define RANK32_1 ssd32_1
#else
/* The float32 dot products of two queries x, y with views [i0, i0 + 16) into sx, sy (each view's sum in value
 * order, the views' values read once for both). */
static void dot32_16(const float *x, const float *y, int i0, float *sx, float *sy)
{
    dot16_pair(STORED_ + i0, ${P_UP}_N_STORED, ${P_UP}_VECTOR_LEN, x, y, sx + i0, sy + i0);
}

/* The same for views [i0, i0 + 4). */
static MAYBE_UNUSED void dot32_4(const float *x, const float *y, int i0, float *sx, float *sy)
{
    const float *v = STORED_ + i0;
    f4 a = f4_set(0.0f), b = a;
    int j;
    for (j = 0; j < ${P_UP}_VECTOR_LEN; j++, v += ${P_UP}_N_STORED) {
        f4 w = f4_load(v);
        a = F4_ADD(a, F4_MUL(f4_set(x[j]), w));
        b = F4_ADD(b, F4_MUL(f4_set(y[j]), w));
    }
    f4_store(sx + i0, a);
    f4_store(sy + i0, b);
}

/* The same for view i alone. */
static MAYBE_UNUSED float dot32_1(const float *x, int i)
{
    float acc = 0.0f;
    int j;
    for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) acc += x[j] * STORED_[(size_t)j * ${P_UP}_N_STORED + (size_t)i];
    return acc;
}

#define RANK32_16 dot32_16
#define RANK32_4 dot32_4
#define RANK32_1 dot32_1

/* A bound E on |(|v_i|^2 - 2 x.v_i) - (SSD_i - |x|^2)| for every view i, with |x|^2 = nx (the exact loop's SSD,
 * x.v_i the float32 dot product): the float32 sum of n products is within gamma_n sum_j |x_j v_j| <=
 * gamma_n |x| |v_i| of x.v_i (Cauchy-Schwarz), twice that in the SSD; the double terms (|x|^2 summed in order,
 * |v|^2, the two operations and the exact loop's own rounding) within (n + 8) 2^-52 (|x|^2 + |v|^2 + 2 |x.v|);
 * products below float32's normal range add at most 2^-126 each. One bound for all views, from the largest
 * |v| (STORED_NORM_MAX; the 1 % covers its rounding): views are ranked by |v_i|^2 - 2 x.v_i, and every view
 * within 2E of the smallest gets its exact SSD. */
static double ranking_slack(double nx)
{
    const double u = 5.9604644775390625e-08, n = ${P_UP}_VECTOR_LEN; /* 2^-24 */
    const double g = n * u / (1.0 - n * u), rx = sqrt(nx);
    return 1.01 * (2.0 * g * rx * STORED_NORM_MAX + 2.0 * n * 1.2e-38)
           + (n + 8.0) * 2.220446049250313e-16 * (nx + STORED_NORM2_MAX + 2.01 * rx * STORED_NORM_MAX);
}

#endif

/* The float32 ranking sums of `count` queries (rows of VECTOR_LEN at q) with every view, rows of N_STORED into
 * s32: SSDs of the query codes for uint8 views, dot products for float32 views. */
static void rank32_all(const float *q, int count, float *s32)
{
    int c, i;
    for (c = 0; c < count; c += 2) { /* in pairs; an odd last query is paired with itself */
        const float *x = q + (size_t)c * ${P_UP}_VECTOR_LEN, *y = c + 1 < count ? x + ${P_UP}_VECTOR_LEN : x;
        float *sx = s32 + (size_t)c * ${P_UP}_N_STORED, *sy = c + 1 < count ? sx + ${P_UP}_N_STORED : sx;
        for (i = 0; i + 16 <= ${P_UP}_N_STORED; i += 16) RANK32_16(x, y, i, sx, sy);
#if ${P_UP}_N_STORED % 16 >= 4 /* (the tails only where there are some: GCC warns of a loop that cannot run) */
        for (; i + 4 <= ${P_UP}_N_STORED; i += 4) RANK32_4(x, y, i, sx, sy);
#endif
#if ${P_UP}_N_STORED % 4
        for (; i < ${P_UP}_N_STORED; i++) {
            sx[i] = RANK32_1(x, i);
            sy[i] = RANK32_1(y, i);
        }
#endif
    }
}

#if STORED_UINT8
/* The float32 ranking's error for uint8 views: |ssd32 - SSD| <= G S + 2 sqrt(S) A + A^2 (+ underflow), S the
 * SSD, A the 2-norm of the query codes' own rounding; 1 % added for the bound's own rounding. */
static double ranking_error(double s, double a)
{
    const double u = 5.9604644775390625e-08; /* 2^-24 */
    const double n = ${P_UP}_VECTOR_LEN + 3.0;   /* a sequential sum, the difference's and the square's rounding */
    double g = n * u / (1.0 - n * u);
    return 1.01 * (g * s + 2.0 * sqrt(s) * a + a * a) + ${P_UP}_VECTOR_LEN * 1.2e-38 * 4.0;
}
#endif

/* Exact familiarities of `count` encoded windows (rows of VECTOR_LEN at X); scratch: the memory's part of the
 * work buffer (its size: famcli/export/c.py). */
static void fast_familiarities(const float *X, int count, void *scratch, double *scores, double *errors)
{
    float *s32 = (float *)scratch;
    int c, i;
#if STORED_UINT8
    /* the queries in code units, (x - offset) / scale, once; their rounding (a) enters the bound */
    float *q = (float *)((unsigned char *)scratch + ALIGN8((size_t)CHUNK * ${P_UP}_N_STORED * sizeof(float)));
    const float offset = (float)STORED_OFFSET, inv = (float)(1.0 / STORED_SCALE);
    double a[CHUNK];
    int j;
    for (c = 0; c < count; c++) {
        const float *x = X + (size_t)c * ${P_UP}_VECTOR_LEN;
        float *qc = q + (size_t)c * ${P_UP}_VECTOR_LEN;
        a[c] = 0.0;
        for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) {
            double m = (fabs((double)x[j]) + fabs(STORED_OFFSET)) / STORED_SCALE;
            qc[j] = (x[j] - offset) * inv;
            a[c] += m * m;
        }
        a[c] = 4.0 * 5.9604644775390625e-08 * sqrt(a[c]);
    }
    rank32_all(q, count, s32);
    for (c = 0; c < count; c++) {
        const float *row = s32 + (size_t)c * ${P_UP}_N_STORED;
        float min32 = row[0];
        double threshold, best = HUGE_VAL;
        for (i = 1; i < ${P_UP}_N_STORED; i++)
            if (row[i] < min32) min32 = row[i];
        /* every view whose float32 SSD may be within its error of the smallest gets its exact SSD */
        threshold = (double)min32 + ranking_error((double)min32, a[c]);
        for (i = 0; i < ${P_UP}_N_STORED; i++) {
            double ssd;
            if ((double)row[i] - ranking_error((double)row[i], a[c]) > threshold) continue;
            ssd = ssd_exact(X + (size_t)c * ${P_UP}_VECTOR_LEN, i);
            if (ssd < best) best = ssd;
        }
#else
    rank32_all(X, count, s32);
    for (c = 0; c < count; c++) {
        const float *x = X + (size_t)c * ${P_UP}_VECTOR_LEN, *row = s32 + (size_t)c * ${P_UP}_N_STORED;
        double nx = 0.0, least = HUGE_VAL, best = HUGE_VAL, limit;
        int j;
        for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) nx += (double)x[j] * (double)x[j];
        for (i = 0; i < ${P_UP}_N_STORED; i++) {
            double t = STORED_NORM2_[i] - 2.0 * (double)row[i];
            if (fabsf(row[i]) <= FLT_MAX && t < least) least = t;
        }
        limit = least + 2.0 * ranking_slack(nx);
        for (i = 0; i < ${P_UP}_N_STORED; i++) { /* a view that is not finite, or within 2E: its exact SSD */
            double ssd;
            if (STORED_NORM2_[i] - 2.0 * (double)row[i] > limit && fabsf(row[i]) <= FLT_MAX) continue;
            ssd = ssd_exact(x, i);
            if (ssd < best) best = ssd;
        }
#endif
        scores[c] = 0.0 - best;
        errors[c] = 0.0;
    }
}
