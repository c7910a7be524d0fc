/* texton histograms: every ${p}x${p} patch of the ${patch_kind} image (pixels 0-255) is labelled with the
 * texton of the largest score sum_j patch_j t_kj / 255 - |t_k|^2 / 2 (the nearest by squared Euclidean
 * distance; first on ties), in double over famcli's float32 coefficients; a window's histogram counts
 * the patches whose corner lies in it, divided by their number (all patches, as the thesis). */
#define PATCH ${p}
#define N_TEXTONS ${K}
#define PATCH_CHANNELS ${channels}
#define PATCH_LEN (PATCH * PATCH * PATCH_CHANNELS)

/* textons / 255, K x PATCH_LEN (row-major dy, dx[, channel]), and -|t|^2/2: famcli's scaled scores */
static const float TEXTONS_[N_TEXTONS * PATCH_LEN] = {
${textons}
};
static const float OFFSETS_[N_TEXTONS] = {
${offsets}
};

/* Work buffer: the image patches are cut from (grey or RGB), the per-column cumulative label counts. */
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

static int prepare_frame(const unsigned char *pixels, int width, int height, int channels, void *work)
{
    unsigned char *img = (unsigned char *)work;
    int *cum = (int *)((unsigned char *)work + off_cum(width, height));
    int hp = height - PATCH + 1, wp = width - PATCH + 1, x, y, k, dy, dx;
    size_t i, n = (size_t)width * (size_t)height;
    if (hp < 1 || wp < 1) return ${P_UP}_ERR_SIZE;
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
    for (k = 0; k < N_TEXTONS * (wp + 1); k++) cum[k] = 0;
    for (y = 0; y < hp; y++) {
        for (x = 0; x < wp; x++) {
            int best = 0;
            double best_score = 0.0;
            for (k = 0; k < N_TEXTONS; k++) {
                const float *t = TEXTONS_ + (size_t)k * PATCH_LEN;
                double s = OFFSETS_[k];
                int j = 0;
                for (dy = 0; dy < PATCH; dy++) {
                    const unsigned char *row = img + ((size_t)(y + dy) * width + x) * PATCH_CHANNELS;
                    for (dx = 0; dx < PATCH * PATCH_CHANNELS; dx++) s += (double)row[dx] * t[j++];
                }
                if (k == 0 || s > best_score) {
                    best = k;
                    best_score = s;
                }
            }
            cum[(size_t)(x + 1) * N_TEXTONS + best]++;
        }
    }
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
