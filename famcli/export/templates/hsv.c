/* HSV histograms: OpenCV's COLOR_RGB2HSV_FULL for uint8 (integer tables, below), pixels with
 * saturation S >= ${s_min} (min_saturation ${min_saturation} on a 0-1 scale), hue bin floor(H B / 256) and value
 * bin floor(V B / 256) with B = ${bins}; the hue histogram then the value histogram, each divided by the
 * number of selected pixels (float32; all zeros when none is selected). */
#define BINS ${bins}
#define S_MIN ${s_min}

/* OpenCV's division tables (hsv_shift 12): sdiv[i] = round((255 << 12) / i), hdiv[i] = round((256 << 12) / (6 i)). */
static const int SDIV[256] = {
${sdiv}
};
static const int HDIV[256] = {
${hdiv}
};

/* Work buffer: per column, the cumulative counts of the 2B bins over the columns before it (ints). */
static size_t off_vector(int w, int h)
{
    (void)h;
    return ALIGN8(((size_t)w + 1) * 2 * BINS * sizeof(int));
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
    int *cum = (int *)work, x, y, k;
    if (channels != 3) return ${P_UP}_ERR_CHANNELS;
    for (k = 0; k < 2 * BINS * (width + 1); k++) cum[k] = 0;
    for (y = 0; y < height; y++) {
        for (x = 0; x < width; x++) {
            const unsigned char *p = pixels + 3 * ((size_t)y * width + x);
            int r = p[0], g = p[1], b = p[2];
            int v = b > g ? b : g, vmin = b < g ? b : g, diff, s, h, vr, vg;
            if (r > v) v = r;
            if (r < vmin) vmin = r;
            diff = v - vmin;
            s = (diff * SDIV[v] + (1 << 11)) >> 12;
            if (s < S_MIN) continue;
            vr = v == r ? -1 : 0;
            vg = v == g ? -1 : 0;
            h = (vr & (g - b)) + (~vr & ((vg & (b - r + 2 * diff)) + ((~vg) & (r - g + 4 * diff))));
            h = (h * HDIV[diff] + (1 << 11)) >> 12;
            if (h < 0) h += 256;
            if (h > 255) h = 255;
            cum[(size_t)(x + 1) * 2 * BINS + ((h * BINS) >> 8)]++;
            cum[(size_t)(x + 1) * 2 * BINS + BINS + ((v * BINS) >> 8)]++;
        }
    }
    for (x = 1; x <= width; x++)
        for (k = 0; k < 2 * BINS; k++) cum[(size_t)x * 2 * BINS + k] += cum[(size_t)(x - 1) * 2 * BINS + k];
    return 0;
}

static int encode_prepared(void *work, int width, int height, int x0, int ww, float *vector)
{
    const int *cum = (const int *)work;
    const int *lo = cum + (size_t)x0 * 2 * BINS, *hi = cum + (size_t)(x0 + ww) * 2 * BINS;
    int k, n_sel = 0;
    (void)width;
    (void)height;
    for (k = 0; k < BINS; k++) n_sel += hi[k] - lo[k];
    for (k = 0; k < 2 * BINS; k++) vector[k] = n_sel > 0 ? (float)(hi[k] - lo[k]) / (float)n_sel : 0.0f;
    return 0;
}
