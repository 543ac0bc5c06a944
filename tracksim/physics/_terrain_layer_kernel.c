/* Compiled kernel of tracksim.physics.terrain_layer: one layer period of TerrainLayer.update in one C call.
 *
 * The same model and the same arithmetic as the numpy reference in terrain_layer.py (its module docstring has the
 * equations: the pads' ground and slip velocities from the chassis twist, the material and soil factors under each
 * pad, the Janosi-Hanamoto shear state integrated exactly over the period, mu_i = mu [f0 + (1 - f0)(1 - exp(-j/K))],
 * the motion-resistance limits and each belt's friction capacity), on buffers bound once (bind) instead of about
 * forty numpy calls on 16-element arrays per period, whose fixed call overhead was most of the layer's cost. The
 * results agree with numpy's to rounding, not bit for bit: numpy computes the chassis-frame twist and the pads'
 * velocities with BLAS (fused multiply-adds, its own summation order) and exp with SIMD routines, this kernel
 * with plain C arithmetic (-ffp-contract=off) and the C library's exp.
 *
 * bind(arrays, scalars) -> capsule: the arrays (views of mjModel/mjData and the layer's own buffers) are held for
 * the life of the capsule; their lengths, item sizes and contiguity are checked once there, nothing per call.
 * update(capsule, v_left, v_right, dt, finish) -> bool: one period; with finish = 0 it stops after the per-pad soil
 * quantities (the caller presses the deformable soil, then calls finish(capsule)).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* The arrays bind() takes, in this order (F: float64, I: int64; W: written; length in units of n pads, r belt
 * rollers, o other geoms (rollers and hull), m materials, or fixed). */
enum {
    A_QVEL_LIN,   /* F 3: free joint linear velocity (world) */
    A_QVEL_ANG,   /* F 3: free joint angular velocity (body frame) */
    A_ROT,        /* F 9: chassis xmat */
    A_COM,        /* F 3: chassis xipos */
    A_SENSORDATA, /* F any */
    A_GEOM_XPOS,  /* F any (3 per geom) */
    A_FRICTION,   /* F W any: geom_friction flat */
    A_SURFACEVEL, /* F W any: geom_surfacevel flat */
    A_FORCERANGE, /* F W any: actuator_forcerange flat */
    A_PAD_FRIC,   /* I n: flat index of each pad's sliding friction */
    A_OTHER_IDS,  /* I o: roller and hull geom ids */
    A_ROLL_FRIC,  /* I r: flat index of each roller's sliding friction */
    A_SV_FLAT,    /* I n+r: flat surfacevel index of pads (x) and rollers (angular z) */
    A_SV_SIDE,    /* I n+r: 0 left, 1 right */
    A_SV_SCALE,   /* F n+r: -1 for pads, -1/r for rollers */
    A_CAP_ADR,    /* I n+r: touch-sensor address of each belt geom */
    A_RESIST,     /* I n: resistance actuator ids */
    A_PAD_X,      /* F n */
    A_PAD_Y,      /* F n */
    A_PAD_Z,      /* F n */
    A_BEHIND_FWD, /* F n: 1/(distance behind the leading edge), belt forward */
    A_BEHIND_BWD, /* F n: the same, belt backward */
    A_MAT_MU,     /* F m */
    A_MAT_K,      /* F m */
    A_MAT_FR,     /* F m */
    A_MAT_MAP,    /* I mrow*mcol (or 1): material index map */
    A_FACT_MU,    /* F fny*fnx (or 1): soil field friction factors */
    A_FACT_FR,    /* F fny*fnx (or 1): soil field resistance factors */
    /* outputs (W) */
    A_OUT_MAT,    /* I n */
    A_OUT_FRCOEF, /* F n */
    A_OUT_LOAD,   /* F n */
    A_OUT_VX,     /* F n */
    A_OUT_UX,     /* F n */
    A_OUT_UY,     /* F n */
    A_OUT_SLIP,   /* F n */
    A_OUT_SHEAR,  /* F n: also the state read */
    A_OUT_MU,     /* F n */
    A_OUT_RINT,   /* F n */
    A_OUT_RSOIL,  /* F n */
    A_OUT_PX,     /* F n */
    A_OUT_PY,     /* F n */
    A_COMPACTION, /* F n: read (the deformable soil's compaction resistance) */
    A_LOADS,      /* F n+r: W the belt geoms' loads */
    A_BELT_OF,    /* I any (one per geom): index into the belt geoms (pads, then rollers), -1: not a belt geom */
    A_BELT_IDS,   /* I n+r: geom id of each belt geom */
    A_BELT_ROLL,  /* I n+r: 1 for rollers */
    A_COUNT
};

/* The scalars, in this order: n, r, o, m, mrow, mcol, map_half_x, map_half_y, map_cell_x, map_cell_y, fny, fnx,
 * field_cell, field_half_x, field_half_y, track_resistance, belt_limit, floor_fraction, max_shear_over_k,
 * inv_roller_radius, then the flags janosi, one_soil, has_map, has_field, positions. */

typedef struct {
    Py_buffer buf[A_COUNT];
    int held;
    Py_ssize_t n, r, o, m, mrow, mcol, fny, fnx;
    double map_hx, map_hy, map_wx, map_wy, field_cell, field_hx, field_hy;
    double track_resistance, belt_limit, floor_fraction, max_shear_over_k, inv_roller_radius;
    int janosi, one_soil, has_map, has_field, positions;
    double belts[2];
} Layer;

#define F(L, a) ((double *)(L)->buf[a].buf)
#define I(L, a) ((int64_t *)(L)->buf[a].buf)

static void layer_free(PyObject *capsule) {
    Layer *L = PyCapsule_GetPointer(capsule, "tracksim.terrain_layer");
    if (L == NULL) return;
    for (int i = 0; i < L->held; i++) PyBuffer_Release(&L->buf[i]);
    PyMem_Free(L);
}

static PyObject *bind(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *arrays;
    Layer s;
    memset(&s, 0, sizeof s);
    if (!PyArg_ParseTuple(args, "O!(nnnnnnddddnnddddddddiiiii)", &PyTuple_Type, &arrays, &s.n, &s.r, &s.o, &s.m,
                          &s.mrow, &s.mcol, &s.map_hx, &s.map_hy, &s.map_wx, &s.map_wy, &s.fny, &s.fnx,
                          &s.field_cell, &s.field_hx, &s.field_hy, &s.track_resistance, &s.belt_limit,
                          &s.floor_fraction, &s.max_shear_over_k, &s.inv_roller_radius, &s.janosi, &s.one_soil, &s.has_map, &s.has_field,
                          &s.positions))
        return NULL;
    if (PyTuple_GET_SIZE(arrays) != A_COUNT) {
        PyErr_Format(PyExc_ValueError, "bind: %d arrays expected, got %zd", A_COUNT, PyTuple_GET_SIZE(arrays));
        return NULL;
    }
    Layer *L = PyMem_Malloc(sizeof(Layer));
    if (L == NULL) return PyErr_NoMemory();
    *L = s;
    const Py_ssize_t n = s.n, nr = s.n + s.r;
    /* minimum lengths; -1: any length */
    const Py_ssize_t need[A_COUNT] = {3, 3, 9, 3, -1, -1, -1, -1, -1, n, s.o, s.r, nr, nr, nr, nr, n, n, n, n, n, n,
                                      s.m, s.m, s.m, s.has_map ? s.mrow * s.mcol : 1,
                                      s.has_field ? s.fny * s.fnx : 1, s.has_field ? s.fny * s.fnx : 1,
                                      n, n, n, n, n, n, n, n, n, n, n, n, n, n, nr, -1, nr, nr};
    const char is_int[A_COUNT] = {[A_PAD_FRIC] = 1, [A_OTHER_IDS] = 1, [A_ROLL_FRIC] = 1, [A_SV_FLAT] = 1,
                                  [A_SV_SIDE] = 1, [A_CAP_ADR] = 1, [A_RESIST] = 1, [A_MAT_MAP] = 1, [A_OUT_MAT] = 1,
                                  [A_BELT_OF] = 1, [A_BELT_IDS] = 1, [A_BELT_ROLL] = 1};
    const char writes[A_COUNT] = {[A_FRICTION] = 1, [A_SURFACEVEL] = 1, [A_FORCERANGE] = 1, [A_OUT_MAT] = 1,
                                  [A_OUT_FRCOEF] = 1, [A_OUT_LOAD] = 1, [A_OUT_VX] = 1, [A_OUT_UX] = 1,
                                  [A_OUT_UY] = 1, [A_OUT_SLIP] = 1, [A_OUT_SHEAR] = 1, [A_OUT_MU] = 1,
                                  [A_OUT_RINT] = 1, [A_OUT_RSOIL] = 1, [A_OUT_PX] = 1, [A_OUT_PY] = 1, [A_LOADS] = 1};
    for (int i = 0; i < A_COUNT; i++) {
        int flags = writes[i] ? (PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_WRITABLE) : (PyBUF_C_CONTIGUOUS | PyBUF_FORMAT);
        if (PyObject_GetBuffer(PyTuple_GET_ITEM(arrays, i), &L->buf[i], flags) < 0) {
            PyErr_Format(PyExc_ValueError, "bind: array %d is not a C-contiguous%s buffer", i,
                         writes[i] ? " writable" : "");
            goto fail;
        }
        L->held = i + 1;
        Py_ssize_t len = L->buf[i].itemsize ? L->buf[i].len / L->buf[i].itemsize : 0;
        if (L->buf[i].itemsize != 8 || (need[i] >= 0 && len < need[i])) {
            PyErr_Format(PyExc_ValueError, "bind: array %d has item size %zd and length %zd (need 8 and >= %zd)", i,
                         L->buf[i].itemsize, len, need[i]);
            goto fail;
        }
        const char *fmt = L->buf[i].format ? L->buf[i].format : "B";
        char code = fmt[0] == '<' || fmt[0] == '=' || fmt[0] == '@' ? fmt[1] : fmt[0];
        if (is_int[i] ? !(code == 'l' || code == 'q') : code != 'd') {
            PyErr_Format(PyExc_ValueError, "bind: array %d has format %s (need %s)", i, fmt,
                         is_int[i] ? "int64" : "float64");
            goto fail;
        }
    }
    L->belts[0] = L->belts[1] = 0.0;
    PyObject *capsule = PyCapsule_New(L, "tracksim.terrain_layer", layer_free);
    if (capsule == NULL) goto fail;
    return capsule;
fail:
    for (int i = 0; i < L->held; i++) PyBuffer_Release(&L->buf[i]);
    PyMem_Free(L);
    return NULL;
}

static Layer *layer_of(PyObject *capsule) { return PyCapsule_GetPointer(capsule, "tracksim.terrain_layer"); }

/* Terrain.material_index_at: floor of the clipped, NaN-to-zero cell coordinate. */
static inline Py_ssize_t material_at(const Layer *L, double x, double y) {
    double fx = (x + L->map_hx) / L->map_wx, fy = (y + L->map_hy) / L->map_wy;
    if (isnan(fx)) fx = 0.0;
    if (isnan(fy)) fy = 0.0;
    fx = fx < 0.0 ? 0.0 : (fx > (double)(L->mcol - 1) ? (double)(L->mcol - 1) : fx);
    fy = fy < 0.0 ? 0.0 : (fy > (double)(L->mrow - 1) ? (double)(L->mrow - 1) : fy);
    return (Py_ssize_t)I(L, A_MAT_MAP)[(Py_ssize_t)floor(fy) * L->mcol + (Py_ssize_t)floor(fx)];
}

/* SoilField.factors_at: nearest grid point (round half to even, as np.rint), clamped to the edge. */
static inline Py_ssize_t field_at(const Layer *L, double x, double y) {
    double c = nearbyint((x + L->field_hx) / L->field_cell), r = nearbyint((y + L->field_hy) / L->field_cell);
    c = c < 0.0 ? 0.0 : (c > (double)(L->fnx - 1) ? (double)(L->fnx - 1) : c);
    r = r < 0.0 ? 0.0 : (r > (double)(L->fny - 1) ? (double)(L->fny - 1) : r);
    return (Py_ssize_t)r * L->fnx + (Py_ssize_t)c;
}

/* Resistance limits, forcerange and each belt's friction capacity (TerrainLayer.update after _pad_soil). */
static int finish_period(Layer *L) {
    const Py_ssize_t n = L->n, r = L->r;
    double *load = F(L, A_OUT_LOAD), *rsoil = F(L, A_OUT_RSOIL), *rint = F(L, A_OUT_RINT), *fr = F(L, A_OUT_FRCOEF);
    const double *compaction = F(L, A_COMPACTION), *mu = F(L, A_OUT_MU);
    double *forcerange = F(L, A_FORCERANGE);
    const int64_t *resist = I(L, A_RESIST);
    for (Py_ssize_t i = 0; i < n; i++) {
        rsoil[i] = fr[i] * load[i] + compaction[i];
        rint[i] = L->track_resistance * load[i];
        double limit = L->track_resistance != 0.0 ? rsoil[i] + rint[i] : rsoil[i];
        forcerange[2 * resist[i] + 1] = limit;
        forcerange[2 * resist[i]] = -limit;
    }
    if (!isfinite(L->belt_limit)) return 0;
    const double *loads = F(L, A_LOADS), *friction = F(L, A_FRICTION);
    const int64_t *side = I(L, A_SV_SIDE), *roll = I(L, A_ROLL_FRIC);
    double capacity[2] = {0.0, 0.0};
    for (Py_ssize_t i = 0; i < n; i++) capacity[side[i]] += loads[i] * mu[i];
    for (Py_ssize_t j = 0; j < r; j++) capacity[side[n + j]] += loads[n + j] * friction[roll[j]];
    return capacity[0] > L->belt_limit || capacity[1] > L->belt_limit;
}

static PyObject *update(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *capsule;
    double v_left, v_right, dt;
    int finish;
    if (!PyArg_ParseTuple(args, "Odddp", &capsule, &v_left, &v_right, &dt, &finish)) return NULL;
    Layer *L = layer_of(capsule);
    if (L == NULL) return NULL;
    const Py_ssize_t n = L->n, nr = L->n + L->r;
    const double belts[2] = {v_left, v_right};
    L->belts[0] = v_left;
    L->belts[1] = v_right;

    /* Belts: pad surfacevel x, roller angular z. */
    double *surfacevel = F(L, A_SURFACEVEL);
    const int64_t *sv_flat = I(L, A_SV_FLAT), *side = I(L, A_SV_SIDE), *cap_adr = I(L, A_CAP_ADR);
    const double *sv_scale = F(L, A_SV_SCALE);
    for (Py_ssize_t j = 0; j < nr; j++) surfacevel[sv_flat[j]] = belts[side[j]] * sv_scale[j];

    /* Chassis-frame twist: v_b = R^T v, omega_b from the free joint. */
    const double *v = F(L, A_QVEL_LIN), *w = F(L, A_QVEL_ANG), *R = F(L, A_ROT), *com = F(L, A_COM);
    double vb[3];
    for (int j = 0; j < 3; j++) vb[j] = v[0] * R[j] + v[1] * R[3 + j] + v[2] * R[6 + j];
    const double *x = F(L, A_PAD_X), *y = F(L, A_PAD_Y), *z = F(L, A_PAD_Z);
    double *vx = F(L, A_OUT_VX), *ux = F(L, A_OUT_UX), *uy = F(L, A_OUT_UY), *px = F(L, A_OUT_PX),
           *py = F(L, A_OUT_PY), *slip = F(L, A_OUT_SLIP), *shear = F(L, A_OUT_SHEAR), *mu_out = F(L, A_OUT_MU),
           *fr_out = F(L, A_OUT_FRCOEF), *load = F(L, A_OUT_LOAD), *loads = F(L, A_LOADS);
    int64_t *mat_out = I(L, A_OUT_MAT);
    const double *sensordata = F(L, A_SENSORDATA), *mat_mu = F(L, A_MAT_MU), *mat_k = F(L, A_MAT_K),
                 *mat_fr = F(L, A_MAT_FR), *fmu = F(L, A_FACT_MU), *ffr = F(L, A_FACT_FR);
    for (Py_ssize_t j = 0; j < nr; j++) loads[j] = sensordata[cap_adr[j]];

    const double abs_l = fabs(v_left), abs_r = fabs(v_right);
    const double *behind_l = v_left >= 0.0 ? F(L, A_BEHIND_FWD) : F(L, A_BEHIND_BWD);
    const double *behind_r = v_right >= 0.0 ? F(L, A_BEHIND_FWD) : F(L, A_BEHIND_BWD);
    const int both_moving = (abs_l < abs_r ? abs_l : abs_r) > 1e-9;
    const double f0 = L->floor_fraction;
    for (Py_ssize_t i = 0; i < n; i++) {
        const int s = (int)side[i];
        vx[i] = vb[0] + z[i] * w[1] - y[i] * w[2];
        ux[i] = vx[i] - belts[s];
        uy[i] = vb[1] - z[i] * w[0] + x[i] * w[2];
        double mu = mat_mu[0], k = mat_k[0], fr = mat_fr[0];
        if (L->positions) {
            px[i] = com[0] + R[0] * x[i] + R[1] * y[i] + R[2] * z[i];
            py[i] = com[1] + R[3] * x[i] + R[4] * y[i] + R[5] * z[i];
            if (!L->one_soil) {
                if (L->has_map) mat_out[i] = material_at(L, px[i], py[i]);
                mu = mat_mu[mat_out[i]];
                k = mat_k[mat_out[i]];
                fr = mat_fr[mat_out[i]];
                if (L->has_field) {
                    Py_ssize_t c = field_at(L, px[i], py[i]);
                    mu = mu * fmu[c];
                    fr = fr * ffr[c];
                }
            }
        }
        load[i] = loads[i];
        slip[i] = hypot(ux[i], uy[i]);
        fr_out[i] = fr;
        if (L->janosi) {
            if (dt > 0.0) {
                const double rate = s == 0 ? behind_l[i] * abs_l : behind_r[i] * abs_r;
                if (both_moving || rate > 1e-9) {
                    const double steady = slip[i] / rate;
                    shear[i] = steady + (shear[i] - steady) * exp(rate * -dt);
                } else {        /* a stopped belt: shear accumulates */
                    const double grown = shear[i] + slip[i] * dt, cap = L->max_shear_over_k * k;
                    shear[i] = grown < cap ? grown : cap;
                }
            }
            mu_out[i] = mu - (mu * (1.0 - f0)) * exp(shear[i] / -k);
        } else {
            mu_out[i] = mu;
        }
    }

    /* Friction: pads (Janosi), rollers and hull (the material under them). */
    double *friction = F(L, A_FRICTION);
    const int64_t *pad_fric = I(L, A_PAD_FRIC);
    for (Py_ssize_t i = 0; i < n; i++) friction[pad_fric[i]] = mu_out[i];
    if (!L->one_soil) {
        const double *xpos = F(L, A_GEOM_XPOS);
        const int64_t *other = I(L, A_OTHER_IDS);
        for (Py_ssize_t j = 0; j < L->o; j++) {
            const double gx = xpos[3 * other[j]], gy = xpos[3 * other[j] + 1];
            double mu = mat_mu[L->has_map ? material_at(L, gx, gy) : 0];
            if (L->has_field) mu = mu * fmu[field_at(L, gx, gy)];
            friction[3 * other[j]] = mu;
        }
    }
    if (!finish) Py_RETURN_NONE;
    return PyBool_FromLong(finish_period(L));
}

static PyObject *finish(PyObject *self, PyObject *capsule) {
    (void)self;
    Layer *L = layer_of(capsule);
    if (L == NULL) return NULL;
    return PyBool_FromLong(finish_period(L));
}

/* A strided view of mjData's contact array (the Python bindings' views of the mjContact fields). */
typedef struct {
    Py_buffer b;
    int held;
} View;

static int view(PyObject *o, View *v, Py_ssize_t itemsize, int ndim, Py_ssize_t rows, Py_ssize_t cols,
                const char *what) {
    if (PyObject_GetBuffer(o, &v->b, PyBUF_STRIDED_RO | PyBUF_FORMAT) < 0) return -1;
    v->held = 1;
    if (v->b.itemsize != itemsize || v->b.ndim != ndim || v->b.shape[0] < rows || (ndim == 2 && v->b.shape[1] < cols)) {
        PyErr_Format(PyExc_ValueError, "traction: %s has the wrong item size or shape", what);
        return -1;
    }
    return 0;
}

#define AT(v, T, i, j) (*(const T *)((const char *)(v).b.buf + (i) * (v).b.strides[0] + \
                                     ((v).b.ndim == 2 ? (j) * (v).b.strides[1] : 0)))

/* traction(capsule, ncon, contact.geom, contact.efc_address, contact.frame, contact.pos, efc_force, geom_xmat,
 * geom_xpos) -> (left, right): TerrainLayer.belt_traction_n, the friction force along each belt contact's surface
 * motion summed per belt, in contact order. */
static PyObject *traction(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *capsule, *o[7];
    Py_ssize_t ncon;
    if (!PyArg_ParseTuple(args, "OnOOOOOOO", &capsule, &ncon, &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6]))
        return NULL;
    Layer *L = layer_of(capsule);
    if (L == NULL) return NULL;
    View v[7];
    memset(v, 0, sizeof v);
    PyObject *result = NULL;
    if (view(o[0], &v[0], 4, 2, ncon, 2, "contact.geom") || view(o[1], &v[1], 4, 1, ncon, 1, "contact.efc_address") ||
        view(o[2], &v[2], 8, 2, ncon, 9, "contact.frame") || view(o[3], &v[3], 8, 2, ncon, 3, "contact.pos") ||
        view(o[4], &v[4], 8, 1, 0, 1, "efc_force") || view(o[5], &v[5], 8, 2, 0, 9, "geom_xmat") ||
        view(o[6], &v[6], 8, 2, 0, 3, "geom_xpos"))
        goto done;
    const int64_t *belt_of = I(L, A_BELT_OF), *belt_ids = I(L, A_BELT_IDS), *roller = I(L, A_BELT_ROLL),
                  *side = I(L, A_SV_SIDE);
    const Py_ssize_t ngeom = L->buf[A_BELT_OF].len / 8, nefc = v[4].b.shape[0];
    double sum[2] = {0.0, 0.0};
    for (Py_ssize_t k = 0; k < ncon; k++) {
        const int g1 = AT(v[0], int32_t, k, 0), g2 = AT(v[0], int32_t, k, 1);
        if (g1 < 0 || g2 < 0 || g1 >= ngeom || g2 >= ngeom) continue;
        const int64_t b1 = belt_of[g1], b2 = belt_of[g2];
        const int on_second = b2 >= 0;
        const int64_t belt = on_second ? b2 : b1;
        const int adr = AT(v[1], int32_t, k, 0);
        if (belt < 0 || adr < 0 || adr + 2 >= nefc) continue;
        const double t1 = AT(v[4], double, adr + 1, 0), t2 = AT(v[4], double, adr + 2, 0);
        double f[3];
        for (int i = 0; i < 3; i++) f[i] = t1 * AT(v[2], double, k, 3 + i) + t2 * AT(v[2], double, k, 6 + i);
        const int64_t id = belt_ids[belt];
        double dir[3] = {AT(v[5], double, id, 0), AT(v[5], double, id, 3), AT(v[5], double, id, 6)};
        if (roller[belt]) {
            double arm[3], axis[3] = {AT(v[5], double, id, 2), AT(v[5], double, id, 5), AT(v[5], double, id, 8)};
            for (int i = 0; i < 3; i++) arm[i] = (AT(v[3], double, k, i) - AT(v[6], double, id, i)) * L->inv_roller_radius;
            dir[0] = axis[1] * arm[2] - axis[2] * arm[1];
            dir[1] = axis[2] * arm[0] - axis[0] * arm[2];
            dir[2] = axis[0] * arm[1] - axis[1] * arm[0];
        }
        const double along = f[0] * dir[0] + f[1] * dir[1] + f[2] * dir[2];
        sum[side[belt]] += along * (on_second ? 1.0 : -1.0);
    }
    result = Py_BuildValue("(dd)", sum[0], sum[1]);
done:
    for (int i = 0; i < 7; i++)
        if (v[i].held) PyBuffer_Release(&v[i].b);
    return result;
}

static PyMethodDef methods[] = {
    {"bind", bind, METH_VARARGS, "Bind a terrain layer's arrays and constants (see the file's header)."},
    {"update", update, METH_VARARGS, "One layer period: update(capsule, v_left, v_right, dt, finish)."},
    {"traction", traction, METH_VARARGS, "TerrainLayer.belt_traction_n from the contact arrays."},
    {"finish", finish, METH_O, "Resistance limits and belt capacity after the deformable soil's press."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_terrain_layer_kernel",
                                    "Compiled kernel of tracksim.physics.terrain_layer.", -1, methods, NULL, NULL, NULL,
                                    NULL};

PyMODINIT_FUNC PyInit__terrain_layer_kernel(void) { return PyModule_Create(&module); }
