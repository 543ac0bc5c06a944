/* Compiled kernel of tracksim.physics.terramechanics: SoilGrid.press and DeformableTerrain's heightfield write.
 *
 * The same model, the same arithmetic in the same order as the numpy reference in terramechanics.py (its module
 * docstring has the equations: Bekker-Wong pressure-sinkage, Wong-Harrison-Garber unloading-reloading, Lyasko
 * slip-sinkage, the telescoping compaction resistance), one loop over the bounding box of each footprint (and of the
 * strip ahead of it) instead of about a hundred numpy calls per update. The results agree with numpy's to rounding,
 * not bit for bit: numpy evaluates pow with SIMD routines on CPUs that have them (AVX-512 here), this kernel with
 * the C library's pow; the work total is a plain sum, numpy's a pairwise one. Which vertices a footprint loads, owns
 * and reads follows from the same comparisons of the same positions (no pow in them), so the two agree on it
 * exactly, vertices on a footprint's edge included.
 *
 * Arrays are passed as contiguous buffers (float64, int64, bool/uint8, float32), unchecked beyond their lengths:
 * the Python side (terramechanics.SoilGrid / DeformableTerrain) owns and sizes them.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

static inline double dmax(double a, double b) { return a > b ? a : b; }
static inline double dmin(double a, double b) { return a < b ? a : b; }

/* k_u = max(k0 + A_u z_u, p_u / max(z_u, 1e-12), 1) [Pa/m] (terramechanics._unload_k). */
static inline double unload_k(double z_u, double p_u, double k0, double au) {
    return dmax(dmax(k0 + au * z_u, p_u / dmax(z_u, 1e-12)), 1.0);
}

/* max(z_u - p_u / k_u, 0) [m] (terramechanics._rebound). */
static inline double rebound(double z_u, double p_u, double k_u) { return dmax(z_u - p_u / k_u, 0.0); }

/* pow(x, y) remembering its last arguments: the vertices of one footprint often repeat them (the same soil under
 * the same pressure, the same rut depth ahead), and pow is most of the kernel's arithmetic. */
typedef struct {
    double x, y, r;
} PowMemo;

static inline double pow_memo(PowMemo *memo, double x, double y) {
    if (x != memo->x || y != memo->y) {
        memo->x = x;
        memo->y = y;
        memo->r = pow(x, y);
    }
    return memo->r;
}

/* Work per area from depth d0 down to d1 [J/m^2] (terramechanics._work_per_area). The powers of a zero-length or
 * zero-depth end of the virgin segment are skipped (they are exactly 0 or cancel exactly). */
static inline double work_per_area(double d0, double d1, double z_u, double p_u, double k_u, double k, double n,
                                   double ks, PowMemo *memo) {
    d1 = dmax(d1, d0);
    double a = dmax(d0, rebound(z_u, p_u, k_u));
    double b = dmin(d1, z_u);
    double seg = dmax(b - a, 0.0);
    double reload = seg * dmax(p_u - k_u * (z_u - 0.5 * (a + b)), 0.0);
    double lo = dmax(d0, z_u);
    double hi = dmax(d1, lo);
    double n1 = n + 1.0;
    if (!(hi > lo)) return reload;
    double virgin = k * ks / n1 * (pow_memo(memo, hi / ks, n1) - (lo > 0.0 ? pow(lo / ks, n1) : 0.0));
    return reload + virgin;
}

typedef struct {
    Py_buffer b;
    int held;
} Buf;

static int get(PyObject *obj, Buf *out, int writable, Py_ssize_t itemsize, Py_ssize_t min_items, const char *name) {
    if (PyObject_GetBuffer(obj, &out->b, (writable ? PyBUF_WRITABLE : 0) | PyBUF_C_CONTIGUOUS) < 0) return -1;
    out->held = 1;
    if (out->b.itemsize != itemsize || out->b.len < min_items * itemsize) {
        PyErr_Format(PyExc_ValueError, "_terramechanics_kernel: %s has item size %zd and %zd bytes, expected item size %zd and "
                     ">= %zd items", name, out->b.itemsize, out->b.len, itemsize, min_items);
        return -1;
    }
    return 0;
}

static void release(Buf *bufs, int n) {
    for (int i = 0; i < n; i++)
        if (bufs[i].held) PyBuffer_Release(&bufs[i].b);
}

/* Stencil half-sizes of a footprint of reach r [m] (SoilGrid._offsets). */
static void stencil(double reach, double half_w, double cellx, double celly, Py_ssize_t *nr, Py_ssize_t *nc) {
    double maxcell = dmax(cellx, celly);
    double r = hypot(reach + maxcell, half_w) + maxcell;
    *nc = (Py_ssize_t)ceil(r / cellx);
    *nr = (Py_ssize_t)ceil(r / celly);
}

/* Vertex rows and columns (row0, row1, col0, col1), inclusive, that can lie in the rectangle s in [s0, s1],
 * |w| <= half_w of a footprint centred at (cx, cy) with heading (hx, hy) (s and w are a vertex's offset dotted with
 * the heading and its normal, so a heading of length h stretches the rectangle by 1/h^2): its bounding box, grown by
 * a millionth of a cell against rounding (a vertex on its edge is in it), within the stencil square of half-sizes (nr, nc) around the centre's vertex (row0, col0), which is all
 * the numpy reference looks at, and within the grid. Rows or columns come out empty (row0 > row1) if none. */
static void footprint_box(double cx, double cy, double hx, double hy, double s0, double s1, double half_w, double ox,
                          double oy, double cellx, double celly, Py_ssize_t row0, Py_ssize_t col0, Py_ssize_t nr,
                          Py_ssize_t nc, Py_ssize_t nrow, Py_ssize_t ncol, Py_ssize_t out[4]) {
    /* A point (s, w) of the footprint is at centre + (s (hx, hy) + w (-hy, hx)) / (hx^2 + hy^2). */
    const double h2 = hx * hx + hy * hy;
    if (!(h2 > 0.0)) {                 /* no heading: every vertex of the stencil has s = w = 0 */
        out[0] = row0 - nr > 0 ? row0 - nr : 0;
        out[1] = row0 + nr < nrow - 1 ? row0 + nr : nrow - 1;
        out[2] = col0 - nc > 0 ? col0 - nc : 0;
        out[3] = col0 + nc < ncol - 1 ? col0 + nc : ncol - 1;
        return;
    }
    const double ux = hx / h2, uy = hy / h2;
    const double xs = fabs(uy) * half_w, ys = fabs(ux) * half_w;
    const double x_lo = dmin(s0 * ux, s1 * ux) - xs, x_hi = dmax(s0 * ux, s1 * ux) + xs;
    const double y_lo = dmin(s0 * uy, s1 * uy) - ys, y_hi = dmax(s0 * uy, s1 * uy) + ys;
    const double margin = 1e-6;
    Py_ssize_t r_lo = (Py_ssize_t)ceil((cy + y_lo - oy) / celly - margin);
    Py_ssize_t r_hi = (Py_ssize_t)floor((cy + y_hi - oy) / celly + margin);
    Py_ssize_t c_lo = (Py_ssize_t)ceil((cx + x_lo - ox) / cellx - margin);
    Py_ssize_t c_hi = (Py_ssize_t)floor((cx + x_hi - ox) / cellx + margin);
    if (r_lo < row0 - nr) r_lo = row0 - nr;
    if (r_hi > row0 + nr) r_hi = row0 + nr;
    if (c_lo < col0 - nc) c_lo = col0 - nc;
    if (c_hi > col0 + nc) c_hi = col0 + nc;
    out[0] = r_lo > 0 ? r_lo : 0;
    out[1] = r_hi < nrow - 1 ? r_hi : nrow - 1;
    out[2] = c_lo > 0 ? c_lo : 0;
    out[3] = c_hi < ncol - 1 ? c_hi : ncol - 1;
}

enum {
    B_CONSTS, B_KMOD, B_NEXP, B_K0, B_AU, B_SOFT, B_DEPTH, B_ZU, B_PU, B_STAMP, B_OLD, B_NEW,
    B_CENTER, B_HEADING, B_PRESSURE, B_SLIP, B_DIRECTION, B_EXTEND, B_DEPTH_OUT, B_RES_OUT, B_COUNT
};

/* press(shape, consts, kmod, nexp, k0, au, soft, depth, z_u, p_u, stamp_of, stamp, old_loaded, n_old, new_loaded,
 *       center, heading, pressure, slip, direction, extend, dt, length, depth_out, resistance_out)
 * consts = (origin_x, origin_y, cell_x, cell_y, width, lag, max_rate, max_depth).
 * Returns (work_j, n_new, row0, row1, col0, col1) with the box of changed vertices (row0 = -1: none), or
 * (-needed,) if new_loaded has room for fewer than the `needed` candidates. */
static PyObject *press(PyObject *self, PyObject *args) {
    (void)self;
    Py_ssize_t nrow, ncol, n_old;
    long long stamp;
    double dt, length;
    PyObject *o[B_COUNT];
    if (!PyArg_ParseTuple(args, "(nn)OOOOOOOOOOLOnOOOOOOOddOO", &nrow, &ncol, &o[B_CONSTS], &o[B_KMOD], &o[B_NEXP],
                          &o[B_K0], &o[B_AU], &o[B_SOFT], &o[B_DEPTH], &o[B_ZU], &o[B_PU], &o[B_STAMP], &stamp,
                          &o[B_OLD], &n_old, &o[B_NEW], &o[B_CENTER], &o[B_HEADING], &o[B_PRESSURE], &o[B_SLIP],
                          &o[B_DIRECTION], &o[B_EXTEND], &dt, &length, &o[B_DEPTH_OUT], &o[B_RES_OUT]))
        return NULL;
    Buf b[B_COUNT];
    memset(b, 0, sizeof b);
    Py_ssize_t n = nrow * ncol;
    PyObject *result = NULL;
    /* The footprint count k is the pressures' length; the other per-footprint buffers must match it. */
    if (get(o[B_PRESSURE], &b[B_PRESSURE], 0, 8, 0, "pressure")) goto done;
    const Py_ssize_t k = b[B_PRESSURE].b.len / 8;
    if (get(o[B_CONSTS], &b[B_CONSTS], 0, 8, 8, "consts") || get(o[B_KMOD], &b[B_KMOD], 0, 8, n, "kmod") ||
        get(o[B_NEXP], &b[B_NEXP], 0, 8, n, "nexp") || get(o[B_K0], &b[B_K0], 0, 8, n, "k0") ||
        get(o[B_AU], &b[B_AU], 0, 8, n, "au") || get(o[B_SOFT], &b[B_SOFT], 0, 1, n, "soft") ||
        get(o[B_DEPTH], &b[B_DEPTH], 1, 8, n, "depth") || get(o[B_ZU], &b[B_ZU], 1, 8, n, "z_u") ||
        get(o[B_PU], &b[B_PU], 1, 8, n, "p_u") || get(o[B_STAMP], &b[B_STAMP], 1, 8, n, "stamp_of") ||
        get(o[B_OLD], &b[B_OLD], 0, 8, n_old, "old_loaded") || get(o[B_NEW], &b[B_NEW], 1, 8, 0, "new_loaded") ||
        get(o[B_CENTER], &b[B_CENTER], 0, 8, 2 * k, "center") ||
        get(o[B_HEADING], &b[B_HEADING], 0, 8, 2 * k, "heading") ||
        get(o[B_SLIP], &b[B_SLIP], 0, 8, k, "slip") ||
        get(o[B_DIRECTION], &b[B_DIRECTION], 0, 8, k, "direction") ||
        get(o[B_EXTEND], &b[B_EXTEND], 0, 8, 2 * k, "extend") ||
        get(o[B_DEPTH_OUT], &b[B_DEPTH_OUT], 1, 8, k, "depth_out") ||
        get(o[B_RES_OUT], &b[B_RES_OUT], 1, 8, k, "resistance_out"))
        goto done;

    const double *consts = b[B_CONSTS].b.buf;
    const double ox = consts[0], oy = consts[1], cellx = consts[2], celly = consts[3], width = consts[4];
    const double lag = consts[5], max_rate = consts[6], max_depth = consts[7];
    const double *kmod = b[B_KMOD].b.buf, *nexp = b[B_NEXP].b.buf, *k0 = b[B_K0].b.buf, *au = b[B_AU].b.buf;
    const unsigned char *soft = b[B_SOFT].b.buf;
    double *depth = b[B_DEPTH].b.buf, *zu = b[B_ZU].b.buf, *pu = b[B_PU].b.buf;
    int64_t *stamp_of = b[B_STAMP].b.buf;
    const int64_t *old_loaded = b[B_OLD].b.buf;
    int64_t *new_loaded = b[B_NEW].b.buf;
    const Py_ssize_t capacity = b[B_NEW].b.len / 8;
    const double *center = b[B_CENTER].b.buf, *heading = b[B_HEADING].b.buf, *pressure = b[B_PRESSURE].b.buf;
    const double *slip = b[B_SLIP].b.buf, *direction = b[B_DIRECTION].b.buf, *extend = b[B_EXTEND].b.buf;
    double *depth_out = b[B_DEPTH_OUT].b.buf, *res_out = b[B_RES_OUT].b.buf;

    const double half_l = 0.5 * length, half_w = 0.5 * width, strip = dmax(cellx, celly);
    const double decay = lag > 0.0 ? exp(-dt / lag) : 0.0;
    const double cell_area = cellx * celly;

    /* Per footprint: extent, slip factor, stencil, then the contact order of SoilGrid._candidates (by reach, then
     * by index). */
    Py_ssize_t *order = malloc((size_t)(k ? k : 1) * sizeof(Py_ssize_t));
    double *scratch = malloc((size_t)(k ? k : 1) * 6 * sizeof(double));
    Py_ssize_t *ints = malloc((size_t)(k ? k : 1) * 12 * sizeof(Py_ssize_t));
    if (!order || !scratch || !ints) {
        free(order); free(scratch); free(ints);
        PyErr_NoMemory();
        goto done;
    }
    double *s_lo = scratch, *s_hi = scratch + k, *reach = scratch + 2 * k, *ks = scratch + 3 * k;
    double *rear_sum = scratch + 4 * k, *depth_sum = scratch + 5 * k;
    Py_ssize_t *cnt = ints, *rear_cnt = ints + k, *boxes = ints + 2 * k;     /* boxes: 2 × 4 per footprint */
    Py_ssize_t m = 0, needed = 0;
    for (Py_ssize_t j = 0; j < k; j++) {
        s_lo[j] = -half_l - extend[2 * j];
        s_hi[j] = half_l + extend[2 * j + 1];
        reach[j] = dmax(-s_lo[j], s_hi[j]);
        double i = dmin(dmax(slip[j], 0.0), 1.0);
        ks[j] = (1.0 + i) / (1.0 - 0.5 * i);
        rear_sum[j] = depth_sum[j] = 0.0;
        cnt[j] = rear_cnt[j] = 0;
        if (pressure[j] > 0.0) {
            /* The vertices it can load (s in [lo, hi]) and those of the strip ahead of it, in its direction. */
            Py_ssize_t nr, nc;
            stencil(reach[j], half_w, cellx, celly, &nr, &nc);
            const double cx = center[2 * j], cy = center[2 * j + 1], hx = heading[2 * j], hy = heading[2 * j + 1];
            const Py_ssize_t col0 = (Py_ssize_t)rint((cx - ox) / cellx), row0 = (Py_ssize_t)rint((cy - oy) / celly);
            Py_ssize_t *under = boxes + 8 * j, *ahead = under + 4;
            footprint_box(cx, cy, hx, hy, s_lo[j], s_hi[j], half_w, ox, oy, cellx, celly, row0, col0, nr, nc, nrow,
                          ncol, under);
            if (direction[j] >= 0.0)
                footprint_box(cx, cy, hx, hy, s_hi[j], s_hi[j] + strip, half_w, ox, oy, cellx, celly, row0, col0, nr,
                              nc, nrow, ncol, ahead);
            else
                footprint_box(cx, cy, hx, hy, s_lo[j] - strip, s_lo[j], half_w, ox, oy, cellx, celly, row0, col0, nr,
                              nc, nrow, ncol, ahead);
            if (under[1] >= under[0] && under[3] >= under[2])
                needed += (under[1] - under[0] + 1) * (under[3] - under[2] + 1);
            Py_ssize_t p = m++;
            while (p > 0 && reach[order[p - 1]] > reach[j]) {
                order[p] = order[p - 1];
                p--;
            }
            order[p] = j;
        }
    }
    if (needed > capacity) {
        free(order); free(scratch); free(ints);
        result = Py_BuildValue("(n)", -needed);
        goto done;
    }

    Py_ssize_t r0 = nrow, r1 = -1, c0 = ncol, c1 = -1, n_new = 0;
    double work = 0.0;
#define GROW_BOX(v)                                         \
    do {                                                    \
        Py_ssize_t rr_ = (v) / ncol, cc_ = (v) % ncol;      \
        if (rr_ < r0) r0 = rr_;                             \
        if (rr_ > r1) r1 = rr_;                             \
        if (cc_ < c0) c0 = cc_;                             \
        if (cc_ > c1) c1 = cc_;                             \
    } while (0)

    /* Pass 1: the vertices under each footprint (the first footprint in contact order owns a shared vertex),
     * their sinkage, plastic state and compaction work; each footprint's mean depth and rear strip. */
    for (int pass = 0; pass < 2; pass++) {
        for (Py_ssize_t q = 0; q < m; q++) {
            const Py_ssize_t j = order[q];
            const double cx = center[2 * j], cy = center[2 * j + 1];
            const double hx = heading[2 * j], hy = heading[2 * j + 1];
            const Py_ssize_t *box = boxes + 8 * j + 4 * pass;
            const double lo = s_lo[j], hi = s_hi[j];
            const int forward = direction[j] >= 0.0;
            const double front = forward ? hi : -lo, back = forward ? -lo : hi;
            const double p = pressure[j], ksj = ks[j];
            PowMemo sink_memo = {NAN, NAN, 0.0}, work_memo = {NAN, NAN, 0.0};
            double ahead_sum = 0.0;
            Py_ssize_t ahead_cnt = 0;
            const double rear_depth = pass ? rear_sum[j] / (double)(rear_cnt[j] > 1 ? rear_cnt[j] : 1) : 0.0;
            /* Row-major over the box: the vertices the predicates select come in the reference's stencil order. */
            for (Py_ssize_t row = box[0]; row <= box[1]; row++) {
                const double ey = oy + (double)row * celly - cy;
                for (Py_ssize_t col = box[2]; col <= box[3]; col++) {
                    const Py_ssize_t v = row * ncol + col;
                    if (!soft[v]) continue;
                    const double ex = ox + (double)col * cellx - cx;
                    const double w = -ex * hy + ey * hx;
                    if (!(fabs(w) <= half_w)) continue;
                    const double s = ex * hx + ey * hy;
                    const double sd = forward ? s : -s;
                    if (pass == 0) {
                        if (!(s >= lo && s < hi)) continue;
                        if (stamp_of[v] != stamp) {
                            stamp_of[v] = stamp;
                            const double kv = kmod[v], nv = nexp[v], z_u = zu[v], p_u = pu[v];
                            const double k_u = unload_k(z_u, p_u, k0[v], au[v]);
                            const double z_plastic = ksj * pow_memo(&sink_memo, p / kv, 1.0 / nv);
                            const double z_elastic = dmin(dmax(z_u - (p_u - p) / k_u, 0.0), z_u);
                            const double target = dmin(z_plastic > z_u ? z_plastic : z_elastic, max_depth);
                            const double d_old = depth[v];
                            double d_new = target > d_old
                                               ? dmin(target + (d_old - target) * decay, d_old + max_rate * dt)
                                               : target;
                            d_new = dmax(d_new, rebound(z_u, p_u, k_u));
                            work += work_per_area(d_old, d_new, z_u, p_u, k_u, kv, nv, ksj, &work_memo);
                            if (d_new > z_u) {
                                zu[v] = d_new;
                                pu[v] = kv * pow(d_new / ksj, nv);
                            }
                            depth[v] = d_new;
                            new_loaded[n_new++] = v;
                            GROW_BOX(v);
                            depth_sum[j] += d_new;
                            cnt[j]++;
                        }
                        if (sd < -back + strip) {
                            rear_sum[j] += depth[v];
                            rear_cnt[j]++;
                        }
                    } else if (sd >= front && sd < front + strip) {
                        const double z_u = zu[v], p_u = pu[v];
                        ahead_sum += work_per_area(depth[v], rear_depth, z_u, p_u, unload_k(z_u, p_u, k0[v], au[v]),
                                                   kmod[v], nexp[v], ksj, &work_memo);
                        ahead_cnt++;
                    }
                }
            }
            if (pass) res_out[j] = width * ahead_sum / (double)(ahead_cnt > 1 ? ahead_cnt : 1);
        }
        if (pass == 0) {
            /* Vertices no longer under any footprint spring back (before the strips ahead are read). */
            for (Py_ssize_t q = 0; q < n_old; q++) {
                const int64_t v = old_loaded[q];
                if (stamp_of[v] == stamp) continue;
                depth[v] = rebound(zu[v], pu[v], unload_k(zu[v], pu[v], k0[v], au[v]));
                GROW_BOX(v);
            }
        }
    }
#undef GROW_BOX
    for (Py_ssize_t j = 0; j < k; j++) {
        depth_out[j] = depth_sum[j] / (double)(cnt[j] > 1 ? cnt[j] : 1);
        if (!(pressure[j] > 0.0)) res_out[j] = 0.0;
    }
    free(order); free(scratch); free(ints);
    if (r1 < 0) r0 = r1 = c0 = c1 = -1;
    result = Py_BuildValue("(dnnnnn)", work * cell_area, n_new, r0, r1, c0, c1);
done:
    release(b, B_COUNT);
    return result;
}

/* write_surface(depth, soft, base, data, shape, box, low, inv_elevation) -> written box.
 * The collision surface of DeformableTerrain._write: over the box grown by one vertex (clipped to the grid), the
 * depth of soft vertices dilated by their four neighbours (the grid's edge vertex standing in for a missing one),
 * data = (base - depth - low) * inv_elevation as float32. */
static PyObject *write_surface(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *o[4];
    Py_ssize_t nrow, ncol, br0, br1, bc0, bc1;
    double low, inv_elevation;
    if (!PyArg_ParseTuple(args, "OOOO(nn)(nnnn)dd", &o[0], &o[1], &o[2], &o[3], &nrow, &ncol, &br0, &br1, &bc0, &bc1,
                          &low, &inv_elevation))
        return NULL;
    Buf b[4];
    memset(b, 0, sizeof b);
    PyObject *result = NULL;
    Py_ssize_t n = nrow * ncol;
    if (get(o[0], &b[0], 0, 8, n, "depth") || get(o[1], &b[1], 0, 1, n, "soft") || get(o[2], &b[2], 0, 8, n, "base") ||
        get(o[3], &b[3], 1, 4, n, "data"))
        goto done;
    const double *depth = b[0].b.buf, *base = b[2].b.buf;
    const unsigned char *soft = b[1].b.buf;
    float *data = b[3].b.buf;
    Py_ssize_t r0 = br0 - 1 > 0 ? br0 - 1 : 0, r1 = br1 + 1 < nrow - 1 ? br1 + 1 : nrow - 1;
    Py_ssize_t c0 = bc0 - 1 > 0 ? bc0 - 1 : 0, c1 = bc1 + 1 < ncol - 1 ? bc1 + 1 : ncol - 1;
    for (Py_ssize_t r = r0; r <= r1; r++) {
        const double *row = depth + r * ncol;
        const double *up = depth + (r > 0 ? r - 1 : 0) * ncol, *down = depth + (r < nrow - 1 ? r + 1 : r) * ncol;
        for (Py_ssize_t c = c0; c <= c1; c++) {
            double z = row[c];
            if (soft[r * ncol + c]) {
                z = dmax(z, up[c]);
                z = dmax(z, down[c]);
                z = dmax(z, row[c > 0 ? c - 1 : 0]);
                z = dmax(z, row[c < ncol - 1 ? c + 1 : c]);
            }
            data[r * ncol + c] = (float)((base[r * ncol + c] - z - low) * inv_elevation);
        }
    }
    result = Py_BuildValue("(nnnn)", r0, r1, c0, c1);
done:
    release(b, 4);
    return result;
}

static PyMethodDef methods[] = {
    {"press", press, METH_VARARGS, "SoilGrid.press on contiguous buffers (see terramechanics.SoilGrid)."},
    {"write_surface", write_surface, METH_VARARGS,
     "DeformableTerrain's heightfield write of a box (see terramechanics.DeformableTerrain._write)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_terramechanics_kernel",
                                    "Compiled kernel of tracksim.physics.terramechanics.", -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__terramechanics_kernel(void) { return PyModule_Create(&module); }
