/* greyscale (OpenCV's COLOR_RGB2GRAY for uint8: (9798 R + 19235 G + 3735 B + 2^14) >> 15) and the
 * area-averaging resize of a window to ${VW}x${VH} (OpenCV's INTER_AREA for uint8). */
#define VW ${VW}
#define VH ${VH}

typedef struct {
    int di;      /* output index */
    int si;      /* input index */
    float alpha; /* weight */
} area_tab;

/* The area tables' window size and lengths: built once per frame for all its windows (all as wide). */
typedef struct {
    int sw, sh, nx, ny;
} area_key;

/* Work buffer: the grey frame, the resized window, the tables' key, the two area tables, two rows of sums, a vector. */
static size_t off_small(int w, int h) { return ALIGN8((size_t)w * (size_t)h); }
static size_t off_key(int w, int h) { return off_small(w, h) + ALIGN8((size_t)VW * VH); }
static size_t off_xtab(int w, int h) { return off_key(w, h) + ALIGN8(sizeof(area_key)); }
static size_t off_ytab(int w, int h) { return off_xtab(w, h) + ALIGN8(2 * (size_t)w * sizeof(area_tab)); }
static size_t off_buf(int w, int h) { return off_ytab(w, h) + ALIGN8(2 * (size_t)h * sizeof(area_tab)); }
static size_t off_vector(int w, int h) { return off_buf(w, h) + ALIGN8(2 * (size_t)VW * sizeof(float)); }

/* The batch: every window of a step resized at once (as wide, step columns apart), [window][VH][VW], and
 * the resize's two rows of sums across windows ([VW][window]). */
typedef struct {
    int first, step, n, ww; /* n = 0: no batch */
} batch_key;
static size_t off_bkey(int w, int h) { return off_vector(w, h) + ALIGN8((size_t)${P_UP}_VECTOR_LEN * sizeof(float)); }
static size_t off_bsmall(int w, int h) { return off_bkey(w, h) + ALIGN8(sizeof(batch_key)); }
static size_t off_bbuf(int w, int h) { return off_bsmall(w, h) + ALIGN8(((size_t)w + 1) * VW * VH); }
static size_t off_bgray(int w, int h) { return off_bbuf(w, h) + ALIGN8(2 * ((size_t)w + 1) * VW * sizeof(float)); }
/* Where the column scale is exact in binary, the frame's strips resized once (prepare_windows): a strip's x table
 * (its rows of sums use the batch's, its pixels the float frame's place). */
static size_t off_sxtab(int w, int h) { return off_bgray(w, h) + ALIGN8((size_t)w * (size_t)h * sizeof(float)); }
static size_t off_rep_end(int w, int h) { return off_sxtab(w, h) + ALIGN8(2 * (size_t)w * sizeof(area_tab)); }

static float *work_vector(void *work, int w, int h)
{
    return (float *)((unsigned char *)work + off_vector(w, h));
}

static int prepare_frame(const unsigned char *pixels, int width, int height, int channels, void *work)
{
    unsigned char *gray = (unsigned char *)work;
    size_t i, n = (size_t)width * (size_t)height;
    ((area_key *)(gray + off_key(width, height)))->sw = 0; /* no tables yet for this frame */
    ((batch_key *)(gray + off_bkey(width, height)))->n = 0;  /* nor a batch of windows */
    if (channels == 1) {
        memcpy(gray, pixels, n);
    } else if (channels == 3) {
        for (i = 0; i < n; i++) {
            const unsigned char *p = pixels + 3 * i;
            gray[i] = (unsigned char)((9798 * p[0] + 19235 * p[1] + 3735 * p[2] + (1 << 14)) >> 15);
        }
    } else {
        return ${P_UP}_ERR_CHANNELS;
    }
    return 0;
}

/* OpenCV's table of source cells per output cell (computeResizeAreaTab). */
static int area_table(int ssize, int dsize, double scale, area_tab *tab)
{
    int k = 0, dx, sx;
    for (dx = 0; dx < dsize; dx++) {
        double fsx1 = dx * scale, fsx2 = fsx1 + scale;
        double cell = scale < ssize - fsx1 ? scale : ssize - fsx1;
        int sx1 = (int)ceil(fsx1), sx2 = (int)floor(fsx2);
        if (sx2 > ssize - 1) sx2 = ssize - 1;
        if (sx1 > sx2) sx1 = sx2;
        if (sx1 - fsx1 > 1e-3) {
            tab[k].di = dx;
            tab[k].si = sx1 - 1;
            tab[k++].alpha = (float)((sx1 - fsx1) / cell);
        }
        for (sx = sx1; sx < sx2; sx++) {
            tab[k].di = dx;
            tab[k].si = sx;
            tab[k++].alpha = (float)(1.0 / cell);
        }
        if (fsx2 - sx2 > 1e-3) {
            double a = fsx2 - sx2;
            if (a > 1.0) a = 1.0;
            if (a > cell) a = cell;
            tab[k].di = dx;
            tab[k].si = sx2;
            tab[k++].alpha = (float)(a / cell);
        }
    }
    return k;
}

/* The x and y tables of a sw x sh window, built once per frame (the key says for which size). */
static void area_tables(void *work, int w, int h, int sw, int sh, int *nx, int *ny)
{
    area_key *key = (area_key *)((unsigned char *)work + off_key(w, h));
    if (key->sw != sw || key->sh != sh) {
        key->nx = area_table(sw, VW, 1.0 / ((double)VW / sw), (area_tab *)((unsigned char *)work + off_xtab(w, h)));
        key->ny = area_table(sh, VH, 1.0 / ((double)VH / sh), (area_tab *)((unsigned char *)work + off_ytab(w, h)));
        key->sw = sw;
        key->sh = sh;
    }
    *nx = key->nx;
    *ny = key->ny;
}

static unsigned char round_u8(float v)
{
    long r = lrintf(v); /* round half to even, as OpenCV's saturate_cast */
    return (unsigned char)(r < 0 ? 0 : (r > 255 ? 255 : r));
}

/* cv2.resize(src, (dw, VH), interpolation=cv2.INTER_AREA) of a sw x sh uint8 image (row stride `stride`),
 * sw >= dw and sh >= VH: a whole 2x2 factor sums and rounds half up, other whole factors average in float,
 * others weigh cells by their overlap (OpenCV's three paths), by the tables xtab (sw -> dw) and ytab
 * (sh -> VH) with two rows of dw sums in buf. */
static void resize_area_to(const unsigned char *src, int stride, int sw, int sh, unsigned char *dst, int dw,
                           const area_tab *xtab, int nx, const area_tab *ytab, int ny, float *buf)
{
    double scale_x = 1.0 / ((double)dw / sw), scale_y = 1.0 / ((double)VH / sh);
    int ix = (int)lrint(scale_x), iy = (int)lrint(scale_y), x, y, i, j;
    if (sw == dw && sh == VH) {
        for (y = 0; y < VH; y++) memcpy(dst + (size_t)y * dw, src + (size_t)y * stride, (size_t)dw);
        return;
    }
    if (fabs(scale_x - ix) < 2.220446049250313e-16 && fabs(scale_y - iy) < 2.220446049250313e-16) {
        int area = ix * iy;
        float inv_area = 1.f / (float)area;
        for (y = 0; y < VH; y++) {
            for (x = 0; x < dw; x++) {
                const unsigned char *s = src + (size_t)y * iy * stride + (size_t)x * ix;
                int sum = 0;
                for (j = 0; j < iy; j++)
                    for (i = 0; i < ix; i++) sum += s[(size_t)j * stride + i];
                dst[(size_t)y * dw + x] = (ix == 2 && iy == 2) ? (unsigned char)((sum + 2) >> 2)
                                                               : round_u8((float)sum * inv_area);
            }
        }
        return;
    }
    {
        float *sum = buf + dw;
        int k, prev_dy = ytab[0].di;
        for (x = 0; x < dw; x++) sum[x] = 0.f;
        for (j = 0; j < ny; j++) {
            const unsigned char *s = src + (size_t)ytab[j].si * stride;
            float beta = ytab[j].alpha;
            int dy = ytab[j].di;
            for (x = 0; x < dw; x++) buf[x] = 0.f;
            for (k = 0; k < nx; k++) buf[xtab[k].di] += (float)s[xtab[k].si] * xtab[k].alpha;
            if (dy != prev_dy) {
                for (x = 0; x < dw; x++) {
                    dst[(size_t)prev_dy * dw + x] = round_u8(sum[x]);
                    sum[x] = beta * buf[x];
                }
                prev_dy = dy;
            } else {
                for (x = 0; x < dw; x++) sum[x] += beta * buf[x];
            }
        }
        for (x = 0; x < dw; x++) dst[(size_t)prev_dy * dw + x] = round_u8(sum[x]);
    }
}

/* One window (sw x sh) resized to VW x VH, with the frame's cached tables. */
static void resize_area(const unsigned char *src, int stride, int sw, int sh, unsigned char *dst, void *work,
                        int w, int h)
{
    int nx, ny;
    area_tables(work, w, h, sw, sh, &nx, &ny);
    resize_area_to(src, stride, sw, sh, dst, VW, (const area_tab *)((unsigned char *)work + off_xtab(w, h)), nx,
                   (const area_tab *)((unsigned char *)work + off_ytab(w, h)), ny,
                   (float *)((unsigned char *)work + off_buf(w, h)));
}

/* Whether OpenCV's column scale of a ww-wide window, 1 / (VW / ww) in double, is ww / VW exactly with at most
 * 20 binary places: then every cell edge it computes is exact (famcli.features.raw._dyadic_scale). */
static int dyadic_scale(int ww)
{
    double scale = 1.0 / ((double)VW / ww), scaled = scale * 1048576.0;
    return scale * VW == (double)ww && scaled == floor(scaled);
}

static int gcd_int(int a, int b)
{
    while (b) {
        int t = a % b;
        a = b;
        b = t;
    }
    return a;
}

/* Where the column scale is exact in binary, windows whose starts differ by p = ww / gcd(ww, VW) columns see
 * the same cell edges, p columns holding q = VW / gcd cells: one resize of the frame's columns from r on
 * (a strip of whole periods) gives every window starting at r modulo p, byte for byte its own resize, as
 * famcli.features.raw.shared_window_cells does. */
static void prepare_strips(void *work, int width, int height, int first, int step, int n, int ww)
{
    unsigned char *base = (unsigned char *)work;
    unsigned char *out = base + off_bsmall(width, height), *strip = base + off_bgray(width, height);
    area_tab *sxtab = (area_tab *)(base + off_sxtab(width, height));
    float *buf = (float *)(base + off_bbuf(width, height));
    int g = gcd_int(ww, VW), p = ww / g, q = VW / g, r, k, y, nx, ny;
    area_tables(work, width, height, ww, height, &nx, &ny); /* the rows' table: the same for every strip */
    for (r = 0; r < p; r++) {
        int periods = (width - r) / p, sw = periods * p, dw = periods * q, found = 0;
        for (k = 0; k < n && !found; k++) found = (first + step * k) % p == r;
        if (!found) continue;
        nx = area_table(sw, dw, 1.0 / ((double)dw / sw), sxtab);
        resize_area_to(base + r, width, sw, height, strip, dw, sxtab, nx,
                       (const area_tab *)(base + off_ytab(width, height)), ny, buf);
        for (k = 0; k < n; k++) {
            int x0 = first + step * k, cell;
            if (x0 % p != r) continue;
            cell = (x0 - r) / p * q;
            for (y = 0; y < VH; y++)
                memcpy(out + (size_t)k * VW * VH + (size_t)y * VW, strip + (size_t)y * dw + cell, VW);
        }
    }
}

/* Every window of a step resized at once where OpenCV weighs cells by overlap and the column scale is not exact
 * in binary: the same operations per window in the same order as resize_area, run across the windows (four
 * to a vector when they are a column apart), so each small image is byte for byte resize_area's
 * (famcli.features.area.area_resize_windows runs the same batch). */
/* The horizontal pass of one source row s for n windows `step` columns apart: buf[x * n + w], output column x
 * of window w, sums its cells' pixel * alpha in the table's order (OpenCV's), four windows to a vector. */
static void horizontal_sums(const float *s, const area_tab *xtab, int nx, int step, int n, float *buf)
{
    int k, m, wi;
    for (m = 0; m < VW * n; m++) buf[m] = 0.f;
    for (k = 0; k < nx; k++) {
        float alpha = xtab[k].alpha, *b = buf + (size_t)xtab[k].di * n;
        const float *sk = s + xtab[k].si;
        wi = 0;
        if (step == 1) {
            f4 a4 = f4_set(alpha);
            for (; wi + 4 <= n; wi += 4) f4_store(b + wi, F4_ADD(f4_load(b + wi), F4_MUL(f4_load(sk + wi), a4)));
        }
        for (; wi < n; wi++) b[wi] += sk[(size_t)wi * step] * alpha;
    }
}

static void prepare_overlaps(void *work, int width, int height, int first, int step, int n, int ww)
{
    unsigned char *base = (unsigned char *)work;
    unsigned char *out = base + off_bsmall(width, height);
    float *buf = (float *)(base + off_bbuf(width, height)), *sum = buf + (size_t)VW * n;
    const area_tab *xtab = (const area_tab *)(base + off_xtab(width, height));
    const area_tab *ytab = (const area_tab *)(base + off_ytab(width, height));
    int nx, ny, j, m, x, wi, prev_dy;
    area_tables(work, width, height, ww, height, &nx, &ny);
    { /* the grey frame as float32 once (exact: 0-255), for four-pixel loads */
        float *g = (float *)(base + off_bgray(width, height));
        size_t i, npx = (size_t)width * (size_t)height;
        for (i = 0; i < npx; i++) g[i] = (float)base[i];
    }
    for (m = 0; m < VW * n; m++) sum[m] = 0.f;
    prev_dy = ytab[0].di;
    for (j = 0; j < ny; j++) {
        const float *s = (const float *)(base + off_bgray(width, height)) + (size_t)ytab[j].si * width + first;
        float beta = ytab[j].alpha;
        int dy = ytab[j].di;
        if (j == 0 || ytab[j].si != ytab[j - 1].si) /* a row that straddles two output rows: its sums kept */
            horizontal_sums(s, xtab, nx, step, n, buf);
        if (dy != prev_dy) {
            for (x = 0; x < VW; x++)
                for (wi = 0; wi < n; wi++) {
                    out[(size_t)wi * VW * VH + (size_t)prev_dy * VW + x] = round_u8(sum[(size_t)x * n + wi]);
                    sum[(size_t)x * n + wi] = beta * buf[(size_t)x * n + wi];
                }
            prev_dy = dy;
        } else {
            f4 b4 = f4_set(beta);
            for (m = 0; m + 4 <= VW * n; m += 4) f4_store(sum + m, F4_ADD(f4_load(sum + m), F4_MUL(b4, f4_load(buf + m))));
            for (; m < VW * n; m++) sum[m] += beta * buf[m];
        }
    }
    for (x = 0; x < VW; x++)
        for (wi = 0; wi < n; wi++) out[(size_t)wi * VW * VH + (size_t)prev_dy * VW + x] = round_u8(sum[(size_t)x * n + wi]);
}

/* Every window of a step resized at once (the strips where the column scale is exact in binary, else the
 * overlap batch; whole factors without an exact scale stay per window), into the batch's small images. */
static void prepare_windows(void *work, int width, int height, int first, int step, int n, int ww)
{
    batch_key *key = (batch_key *)((unsigned char *)work + off_bkey(width, height));
    double scale_x = 1.0 / ((double)VW / ww), scale_y = 1.0 / ((double)VH / height);
    int ix = (int)lrint(scale_x), iy = (int)lrint(scale_y);
    key->n = 0;
    if (n < 2 || ww < VW || height < VH || (ww == VW && height == VH)) return;
    if (dyadic_scale(ww)) {
        prepare_strips(work, width, height, first, step, n, ww);
    } else {
        if (fabs(scale_x - ix) < 2.220446049250313e-16 && fabs(scale_y - iy) < 2.220446049250313e-16) return;
        prepare_overlaps(work, width, height, first, step, n, ww);
    }
    key->first = first;
    key->step = step;
    key->n = n;
    key->ww = ww;
}

/* The window at x0 resized: the batch's, or resized now into the work buffer's small image. */
static const unsigned char *window_small(void *work, int width, int height, int x0, int ww)
{
    unsigned char *base = (unsigned char *)work;
    const batch_key *key = (const batch_key *)(base + off_bkey(width, height));
    unsigned char *small = base + off_small(width, height);
    if (key->n > 0 && ww == key->ww && x0 >= key->first && (x0 - key->first) % key->step == 0 &&
        (x0 - key->first) / key->step < key->n)
        return base + off_bsmall(width, height) + (size_t)((x0 - key->first) / key->step) * VW * VH;
    resize_area(base + x0, width, ww, height, small, work, width, height);
    return small;
}
