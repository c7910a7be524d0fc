/* texton histograms: a ${p}x${p} patch of the ${patch_kind} image (pixels 0-255) is labelled with the
 * texton of the largest score sum_j patch_j t_kj / 255 - |t_k|^2 / 2 (the nearest by squared Euclidean
 * distance; first on ties), in double over famcli's float32 coefficients; a window's histogram counts
 * ${sample_note}, divided by their number. */
#define PATCH ${p}
#define N_TEXTONS ${K}
#define PATCH_CHANNELS ${channels}
#define PATCH_LEN (PATCH * PATCH * PATCH_CHANNELS)
#define N_SAMPLE ${n_sample} /* patches sampled per window; 0: all of them */

/* textons / 255, PATCH_LEN x K (value-major: value j of every texton, then j + 1; values in dy, dx[, channel]
 * order), and -|t|^2/2: famcli's scaled scores */
static const float TEXTONS_[] = {
${textons}
};
static const float OFFSETS_[] = {
${offsets}
};
/* compile-time checks: each array is as long as the sizes the code indexes it by */
typedef char TEXTONS_length_check[(sizeof TEXTONS_ / sizeof TEXTONS_[0] == (size_t)N_TEXTONS * PATCH_LEN) ? 1 : -1];
typedef char OFFSETS_length_check[(sizeof OFFSETS_ / sizeof OFFSETS_[0] == (size_t)N_TEXTONS) ? 1 : -1];

/* Labels are found in float32 first: all textons' scores of a patch at once, four textons to a vector
 * (the textons are stored value-major: value j of every texton, then j + 1; the patch's pixels are
 * converted once, not once per texton); the textons whose score the float32 rounding cannot tell from
 * the best (Higham's gamma_n over 255 sum_j |t_kj| + |offset_k|, TERR_ below) are then scored in double
 * as before, so every label is the double argmax, first on ties. */

/* Per texton, how far its float32 score can be from the exact one: 1.01 gamma_(PATCH_LEN + 2) (255 sum_j |t_kj| +
 * |offset_k|) (Higham; the sum runs from the offset in value order), rounded up (famcli.export.c). */
static const float TERR_[] = {
${texton_error}
};
typedef char TERR_length_check[(sizeof TERR_ / sizeof TERR_[0] == (size_t)N_TEXTONS) ? 1 : -1];
static const double TERR_MAX = ${texton_error_max}; /* the largest of TERR_ */

static double score_exact(const unsigned char *img, int width, int x, int y, int k)
{
    double s = OFFSETS_[k];
    int j = 0, dy, dx;
    for (dy = 0; dy < PATCH; dy++) {
        const unsigned char *row = img + ((size_t)(y + dy) * width + x) * PATCH_CHANNELS;
        for (dx = 0; dx < PATCH * PATCH_CHANNELS; dx++, j++) s += (double)row[dx] * TEXTONS_[(size_t)j * N_TEXTONS + k];
    }
    return s;
}

/* Textons [k, k + 24) scored in six independent four-lane sums (enough chains to keep the adds busy). */
static MAYBE_UNUSED void score24(const f4 *patch, int k, float *s32)
{
    const float *t = TEXTONS_ + k;
    f4 a0 = f4_load(OFFSETS_ + k), a1 = f4_load(OFFSETS_ + k + 4), a2 = f4_load(OFFSETS_ + k + 8),
       a3 = f4_load(OFFSETS_ + k + 12), a4 = f4_load(OFFSETS_ + k + 16), a5 = f4_load(OFFSETS_ + k + 20);
    int j;
    for (j = 0; j < PATCH_LEN; j++, t += N_TEXTONS) {
        f4 p = patch[j];
        a0 = F4_ADD(a0, F4_MUL(p, f4_load(t)));
        a1 = F4_ADD(a1, F4_MUL(p, f4_load(t + 4)));
        a2 = F4_ADD(a2, F4_MUL(p, f4_load(t + 8)));
        a3 = F4_ADD(a3, F4_MUL(p, f4_load(t + 12)));
        a4 = F4_ADD(a4, F4_MUL(p, f4_load(t + 16)));
        a5 = F4_ADD(a5, F4_MUL(p, f4_load(t + 20)));
    }
    f4_store(s32 + k, a0); f4_store(s32 + k + 4, a1); f4_store(s32 + k + 8, a2);
    f4_store(s32 + k + 12, a3); f4_store(s32 + k + 16, a4); f4_store(s32 + k + 20, a5);
}

/* Textons [k, k + 8) in two sums, and [k, k + 4) in one. */
static MAYBE_UNUSED void score8(const f4 *patch, int k, float *s32)
{
    const float *t = TEXTONS_ + k;
    f4 a0 = f4_load(OFFSETS_ + k), a1 = f4_load(OFFSETS_ + k + 4);
    int j;
    for (j = 0; j < PATCH_LEN; j++, t += N_TEXTONS) {
        a0 = F4_ADD(a0, F4_MUL(patch[j], f4_load(t)));
        a1 = F4_ADD(a1, F4_MUL(patch[j], f4_load(t + 4)));
    }
    f4_store(s32 + k, a0);
    f4_store(s32 + k + 4, a1);
}

static MAYBE_UNUSED void score4(const f4 *patch, int k, float *s32)
{
    const float *t = TEXTONS_ + k;
    f4 a0 = f4_load(OFFSETS_ + k);
    int j;
    for (j = 0; j < PATCH_LEN; j++, t += N_TEXTONS) a0 = F4_ADD(a0, F4_MUL(patch[j], f4_load(t)));
    f4_store(s32 + k, a0);
}

/* Every texton's float32 score of a patch (PATCH_LEN pixel values, each broadcast to four lanes) into s32.
 * The last textons (K not a multiple of 4) are scored as the last four: the ones scored twice get the
 * same value both times, the same operations in the same order. */
static void scores32(const f4 *patch, const float *patch1, float *s32)
{
    int k = 0, j;
#if N_TEXTONS >= 4
    for (; k + 24 <= N_TEXTONS; k += 24) score24(patch, k, s32);
    for (; k + 8 <= N_TEXTONS; k += 8) score8(patch, k, s32);
    for (; k + 4 <= N_TEXTONS; k += 4) score4(patch, k, s32);
    if (k < N_TEXTONS) score4(patch, N_TEXTONS - 4, s32);
    (void)patch1;
    (void)j;
#else
    for (; k < N_TEXTONS; k++) {
        float a = OFFSETS_[k];
        for (j = 0; j < PATCH_LEN; j++) a += patch1[j] * TEXTONS_[(size_t)j * N_TEXTONS + k];
        s32[k] = a;
    }
    (void)patch;
#endif
}

/* The texton of the patch with its corner at column x, row y of img (width pixels per row). */
static int patch_label(const unsigned char *img, int width, int x, int y)
{
    f4 patch[PATCH_LEN];
    float patch1[PATCH_LEN], s32[N_TEXTONS], floor32, top, second;
    int best = 0, k, dy, dx, j = 0, first = 1;
    double lo, best_score = 0.0;
    for (dy = 0; dy < PATCH; dy++) {
        const unsigned char *row = img + ((size_t)(y + dy) * width + x) * PATCH_CHANNELS;
        for (dx = 0; dx < PATCH * PATCH_CHANNELS; dx++, j++) {
            patch1[j] = (float)row[dx];
            patch[j] = f4_set(patch1[j]);
        }
    }
    scores32(patch, patch1, s32);
    top = s32[0];
    second = -HUGE_VALF;
    for (k = 1; k < N_TEXTONS; k++) { /* the best (the first on equal scores) and the runner-up, in one pass */
        if (s32[k] > top) {
            second = top;
            top = s32[k];
            best = k;
        } else if (s32[k] > second) {
            second = s32[k];
        }
    }
    /* any texton within reach of the best: s32 + its error >= the best's score - its error; no texton's
     * error exceeds TERR_MAX, so a float32 pre-test against a threshold rounded down finds them all */
    lo = (double)s32[best] - (double)TERR_[best];
    floor32 = (float)(lo - TERR_MAX);
    if ((double)floor32 > lo - TERR_MAX) floor32 = nextafterf(floor32, -HUGE_VALF);
    if (second < floor32) return best; /* no other texton within reach */
    for (k = 0; k < N_TEXTONS; k++) { /* in texton order: the first of equal double scores wins */
        double s;
        if (s32[k] < floor32 || (double)s32[k] + (double)TERR_[k] < lo) continue;
        s = score_exact(img, width, x, y, k);
        if (first || s > best_score) {
            best = k;
            best_score = s;
            first = 0;
        }
    }
    return best;
}

/* The image patches are cut from (grey or RGB): the first part of the work buffer. */
static int copy_image(const unsigned char *pixels, int width, int height, int channels, unsigned char *img)
{
    size_t i, n = (size_t)width * (size_t)height;
#if PATCH_CHANNELS == 1
    if (channels == 1) {
        memcpy(img, pixels, n);
    } else if (channels == 3) {
        for (i = 0; i < n; i++) {
            const unsigned char *p = pixels + 3 * i;
            img[i] = (unsigned char)((9798 * p[0] + 19235 * p[1] + 3735 * p[2] + (1 << 14)) >> 15);
        }
    } else {
        return ${P_UP}_ERR_CHANNELS;
    }
#else
    if (channels != 3) return ${P_UP}_ERR_CHANNELS; /* colour textons need RGB frames */
    memcpy(img, pixels, 3 * n);
    (void)i;
#endif
    return 0;
}

#if N_SAMPLE == 0
/* Work buffer: the image, the per-column cumulative label counts (every patch labelled once per frame). */
static size_t off_cum(int w, int h)
{
    return ALIGN8((size_t)w * (size_t)h * PATCH_CHANNELS);
}

static size_t off_vector(int w, int h)
{
    return off_cum(w, h) + ALIGN8(((size_t)w + 1) * N_TEXTONS * sizeof(int));
}

static float *work_vector(void *work, int w, int h)
{
    return (float *)((unsigned char *)work + off_vector(w, h));
}

/* The representation's end of the work buffer, and (nothing to share here) the step's windows. */
static size_t off_rep_end(int w, int h) { return off_vector(w, h) + ALIGN8((size_t)${P_UP}_VECTOR_LEN * sizeof(float)); }

static void prepare_windows(void *work, int width, int height, int first, int step, int n, int ww)
{
    (void)work, (void)width, (void)height, (void)first, (void)step, (void)n, (void)ww;
}

static int prepare_frame(const unsigned char *pixels, int width, int height, int channels, void *work)
{
    unsigned char *img = (unsigned char *)work;
    int *cum = (int *)((unsigned char *)work + off_cum(width, height));
    int hp = height - PATCH + 1, wp = width - PATCH + 1, x, y, k, err;
    if (hp < 1 || wp < 1) return ${P_UP}_ERR_SIZE;
    err = copy_image(pixels, width, height, channels, img);
    if (err) return err;
    for (k = 0; k < N_TEXTONS * (wp + 1); k++) cum[k] = 0;
    for (y = 0; y < hp; y++)
        for (x = 0; x < wp; x++) cum[(size_t)(x + 1) * N_TEXTONS + patch_label(img, width, x, y)]++;
    for (x = 1; x <= wp; x++)
        for (k = 0; k < N_TEXTONS; k++) cum[(size_t)x * N_TEXTONS + k] += cum[(size_t)(x - 1) * N_TEXTONS + k];
    return 0;
}

static int encode_prepared(void *work, int width, int height, int x0, int ww, float *vector)
{
    const int *cum = (const int *)((const unsigned char *)work + off_cum(width, height));
    int hp = height - PATCH + 1, wwp = ww - PATCH + 1, k;
    const int *lo = cum + (size_t)x0 * N_TEXTONS, *hi = cum + (size_t)(x0 + wwp) * N_TEXTONS;
    double total;
    if (hp < 1 || wwp < 1) return ${P_UP}_ERR_SIZE;
    total = (double)hp * (double)wwp;
    for (k = 0; k < N_TEXTONS; k++) vector[k] = (float)((double)(hi[k] - lo[k]) / total);
    return 0;
}
#else
/* Sampled patches (famcli.features.sampling): PCG32 (pcg32_srandom_r / pcg32_random_r of the PCG C
 * library) seeded with initstate = the sum of the frame's bytes mod 2^32 and initseq = the model's
 * seed; each output r draws position floor(r * total / 2^32) of the window's total patch corners
 * (row-major, window-relative), repeats skipped, until N_SAMPLE distinct positions: one pattern per
 * frame and window width, laid over every window. A window of no more than N_SAMPLE patches counts
 * them all. Labels are computed when first needed and kept for the frame. */
static const uint64_t SAMPLE_SEED = ${random_state}u;

typedef struct {
    uint64_t state, inc;
} pcg32_t;

static uint32_t pcg32_next(pcg32_t *g)
{
    uint64_t old = g->state;
    uint32_t xorshifted, rot;
    g->state = old * 6364136223846793005u + g->inc;
    xorshifted = (uint32_t)(((old >> 18) ^ old) >> 27);
    rot = (uint32_t)(old >> 59);
    return (xorshifted >> rot) | (xorshifted << ((0u - rot) & 31u));
}

static void pcg32_seed(pcg32_t *g, uint64_t initstate, uint64_t initseq)
{
    g->state = 0u;
    g->inc = (initseq << 1) | 1u;
    (void)pcg32_next(g);
    g->state += initstate;
    (void)pcg32_next(g);
}

typedef struct {
    uint32_t key;    /* the frame's byte sum mod 2^32 */
    int pattern_ww;  /* the window width the pattern was drawn for (0: none yet) */
} sample_state;

/* Work buffer: the image, a label per patch (-1: not yet), a bitmap of drawn positions, the pattern. */
static size_t off_state(int w, int h) { return ALIGN8((size_t)w * (size_t)h * PATCH_CHANNELS); }
static size_t off_labels(int w, int h) { return off_state(w, h) + ALIGN8(sizeof(sample_state)); }
static size_t off_bits(int w, int h) { return off_labels(w, h) + ALIGN8((size_t)w * (size_t)h * sizeof(int)); }
static size_t off_pattern(int w, int h) { return off_bits(w, h) + ALIGN8(((size_t)w * (size_t)h + 7u) / 8u); }
static size_t off_vector(int w, int h) { return off_pattern(w, h) + ALIGN8((size_t)N_SAMPLE * sizeof(int)); }

static float *work_vector(void *work, int w, int h)
{
    return (float *)((unsigned char *)work + off_vector(w, h));
}

/* The representation's end of the work buffer, and (nothing to share here) the step's windows. */
static size_t off_rep_end(int w, int h) { return off_vector(w, h) + ALIGN8((size_t)${P_UP}_VECTOR_LEN * sizeof(float)); }

static void prepare_windows(void *work, int width, int height, int first, int step, int n, int ww)
{
    (void)work, (void)width, (void)height, (void)first, (void)step, (void)n, (void)ww;
}

static int prepare_frame(const unsigned char *pixels, int width, int height, int channels, void *work)
{
    unsigned char *base = (unsigned char *)work;
    sample_state *st = (sample_state *)(base + off_state(width, height));
    int *labels = (int *)(base + off_labels(width, height));
    int hp = height - PATCH + 1, wp = width - PATCH + 1, err;
    size_t i, n = (size_t)width * (size_t)height * (size_t)channels;
    uint32_t key = 0;
    if (hp < 1 || wp < 1) return ${P_UP}_ERR_SIZE;
    err = copy_image(pixels, width, height, channels, base);
    if (err) return err;
    for (i = 0; i < n; i++) key += pixels[i]; /* unsigned: wraps modulo 2^32 */
    st->key = key;
    st->pattern_ww = 0;
    for (i = 0; i < (size_t)hp * (size_t)wp; i++) labels[i] = -1;
    return 0;
}

/* The label of patch `at` of the frame's grid (row-major, width - PATCH + 1 a row), computed when first needed. */
static int label_at(void *work, int width, int height, size_t at)
{
    unsigned char *base = (unsigned char *)work;
    int *labels = (int *)(base + off_labels(width, height));
    size_t wp = (size_t)(width - PATCH + 1);
    if (labels[at] < 0) labels[at] = patch_label(base, width, (int)(at % wp), (int)(at / wp));
    return labels[at];
}

static int label_of(void *work, int width, int height, int x, int y)
{
    return label_at(work, width, height, (size_t)y * (size_t)(width - PATCH + 1) + (size_t)x);
}

static int encode_prepared(void *work, int width, int height, int x0, int ww, float *vector)
{
    unsigned char *base = (unsigned char *)work;
    sample_state *st = (sample_state *)(base + off_state(width, height));
    int *pattern = (int *)(base + off_pattern(width, height));
    int hp = height - PATCH + 1, wwp = ww - PATCH + 1, k, i, x, y;
    int counts[N_TEXTONS];
    double total;
    if (hp < 1 || wwp < 1) return ${P_UP}_ERR_SIZE;
    for (k = 0; k < N_TEXTONS; k++) counts[k] = 0;
    total = (double)hp * (double)wwp;
    if (total <= (double)N_SAMPLE) { /* no more patches than the sample: all of them */
        for (y = 0; y < hp; y++)
            for (x = 0; x < wwp; x++) counts[label_of(work, width, height, x0 + x, y)]++;
    } else {
        if (st->pattern_ww != ww) {
            unsigned char *bits = base + off_bits(width, height);
            uint32_t positions = (uint32_t)hp * (uint32_t)wwp;
            pcg32_t g;
            int drawn = 0;
            memset(bits, 0, ((size_t)positions + 7u) / 8u);
            pcg32_seed(&g, st->key, SAMPLE_SEED);
            while (drawn < N_SAMPLE) {
                uint32_t pos = (uint32_t)(((uint64_t)pcg32_next(&g) * positions) >> 32);
                if (!(bits[pos >> 3] & (1u << (pos & 7u)))) {
                    bits[pos >> 3] |= (unsigned char)(1u << (pos & 7u));
                    /* decoded once per pattern: the position's patch in the frame's label grid, less x0 */
                    pattern[drawn++] = (int)(pos / (uint32_t)wwp) * (width - PATCH + 1) + (int)(pos % (uint32_t)wwp);
                }
            }
            st->pattern_ww = ww;
        }
        for (i = 0; i < N_SAMPLE; i++) counts[label_at(work, width, height, (size_t)(x0 + pattern[i]))]++;
        total = (double)N_SAMPLE;
    }
    for (k = 0; k < N_TEXTONS; k++) vector[k] = (float)((double)counts[k] / total);
    return 0;
}
#endif
