/* perfect memory: familiarity = -min_i SSD(x, v_i) over the ${n_stored} stored views (thesis eq. 1), in double.
 *
 * The window step ranks the views in float32 first: each SSD over LANES partial sums (one fixed order,
 * which compilers vectorise on SSE/AVX and NEON without reassociating), then the exact double SSD of
 * every view the float32 sums cannot tell from the best, by their error bound (the sums' rounding,
 * Higham's gamma_n, and the rounding of the query's codes for uint8 views): the result is the double
 * minimum the full double loop gives, to the last bit. */
#define MEMORY_SCRATCH_BYTES (ALIGN8((size_t)${P_UP}_N_STORED * sizeof(float)) + ALIGN8((size_t)${P_UP}_VECTOR_LEN * sizeof(float)))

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

/* sum_j (a_j - b_j)^2 in float32: LANES partial sums, then the lanes pairwise, then the tail. */
static float ssd32(const float *a, const STORED_TYPE *b)
{
    float acc[LANES], tail = 0.0f;
    int j, l;
    for (l = 0; l < LANES; l++) acc[l] = 0.0f;
    for (j = 0; j + LANES <= ${P_UP}_VECTOR_LEN; j += LANES)
        for (l = 0; l < LANES; l++) {
            float d = a[j + l] - (float)b[j + l];
            acc[l] += d * d;
        }
    for (; j < ${P_UP}_VECTOR_LEN; j++) {
        float d = a[j] - (float)b[j];
        tail += d * d;
    }
    for (l = LANES / 2; l >= 1; l /= 2)
        for (j = 0; j < l; j++) acc[j] += acc[j + l];
    return acc[0] + tail;
}

/* The float32 ranking's error: |ssd32 - SSD| <= G S + 2 sqrt(S) A + A^2 (+ underflow), S the SSD, A the
 * 2-norm of the query codes' own rounding (0 for float32 views); 1 % added for the bound's own rounding. */
static double ranking_error(double s, double a)
{
    const double u = 5.9604644775390625e-08; /* 2^-24 */
    const double n = SUM_DEPTH + 2.0; /* and the difference's rounding */
    double g = n * u / (1.0 - n * u);
    return 1.01 * (g * s + 2.0 * sqrt(s) * a + a * a) + ${P_UP}_VECTOR_LEN * 1.2e-38 * 4.0;
}

/* familiarity of an encoded view (VECTOR_LEN values), exact in double; scratch: MEMORY_SCRATCH_BYTES */
static double fast_familiarity(const float *vector, void *scratch, double *error_bound)
{
    float *s32 = (float *)scratch;
    float *query = (float *)((unsigned char *)scratch + ALIGN8((size_t)${P_UP}_N_STORED * sizeof(float)));
    double lo, threshold, best = HUGE_VAL, a = 0.0;
    float min32 = HUGE_VALF;
    int i, j;
#if STORED_UINT8
    { /* the query in code units, (x - offset) / scale, once; its rounding enters the bound */
        const float offset = (float)STORED_OFFSET, inv = (float)(1.0 / STORED_SCALE);
        for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) {
            double m = (fabs((double)vector[j]) + fabs(STORED_OFFSET)) / STORED_SCALE;
            query[j] = (vector[j] - offset) * inv;
            a += m * m;
        }
        a = 4.0 * 5.9604644775390625e-08 * sqrt(a);
    }
#else
    for (j = 0; j < ${P_UP}_VECTOR_LEN; j++) query[j] = vector[j];
#endif
    for (i = 0; i < ${P_UP}_N_STORED; i++) {
        s32[i] = ssd32(query, STORED_ + (size_t)i * ${P_UP}_VECTOR_LEN);
        if (s32[i] < min32) min32 = s32[i];
    }
    /* every view whose float32 SSD may be within its error of the smallest gets its exact SSD */
    lo = (double)min32;
    threshold = lo + ranking_error(lo, a);
    for (i = 0; i < ${P_UP}_N_STORED; i++) {
        double s = (double)s32[i];
        if (s - ranking_error(s, a) <= threshold) {
            double ssd = ssd_exact(vector, i);
            if (ssd < best) best = ssd;
        }
    }
    *error_bound = 0.0;
    return 0.0 - best;
}

static double exact_familiarity(const float *vector, void *scratch)
{
    (void)scratch;
    return ${P}_familiarity(vector);
}
