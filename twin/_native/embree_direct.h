/* Embree 4 called from C: the few entry points the bounce gather traces with, bound at run
 * time from the libembree4 that embreex ships (twin/bounce_native.py finds it and calls
 * embree_open), so the build needs no Embree headers and a machine without the library
 * keeps the embreex path.
 *
 * The declarations below are Embree 4's C API (include/embree4/rtcore_*.h, Apache-2.0) for
 * single rays on triangle meshes, the subset embreex 4 binds itself (its rtcore_*.pxd): the
 * same ray set-up as embreex's EmbreeScene.run (tnear 0, tfar 1e37 for INTERSECT, mask all,
 * flags 0, time 0, invalid IDs; occluded where the returned tfar < 0) and the same scene
 * (a robust scene, one triangle geometry of float3 vertices, stride 16 bytes, uint3
 * indices), so a ray gets the answer embreex gives it.
 *
 * The hit structure is padded: a library built with more instance levels (instID[L],
 * instPrimID[L] after geomID) writes past instID[0]; primID and geomID sit before them.
 */
#ifndef TWIN_NATIVE_EMBREE_DIRECT_H
#define TWIN_NATIVE_EMBREE_DIRECT_H

#include <dlfcn.h>
#include <stdint.h>

#define TWIN_RTC_INVALID_ID 0xFFFFFFFFu
#define TWIN_RTC_SCENE_FLAG_ROBUST (1 << 2)
#define TWIN_RTC_GEOMETRY_TYPE_TRIANGLE 0
#define TWIN_RTC_BUFFER_TYPE_INDEX 0
#define TWIN_RTC_BUFFER_TYPE_VERTEX 1
#define TWIN_RTC_FORMAT_UINT3 0x5003
#define TWIN_RTC_FORMAT_FLOAT3 0x9003
/* embreex's tfar of an INTERSECT ray without a distance */
#define TWIN_RTC_FAR 1e37f

typedef struct __attribute__((aligned(16))) {
    float org_x, org_y, org_z, tnear;
    float dir_x, dir_y, dir_z, time;
    float tfar;
    unsigned int mask, id, flags;
} twin_rtc_ray;

typedef struct __attribute__((aligned(16))) {
    float ng_x, ng_y, ng_z, u, v;
    unsigned int prim_id, geom_id;
    unsigned int inst[32]; /* instID[L] (and instPrimID[L]) of any build: room to spare */
} twin_rtc_hit;

typedef struct {
    twin_rtc_ray ray;
    twin_rtc_hit hit;
} twin_rtc_rayhit;

/* a packet of 16 rays (RTCRay16: each field over the 16 rays) */
typedef struct __attribute__((aligned(64))) {
    float org_x[16], org_y[16], org_z[16], tnear[16];
    float dir_x[16], dir_y[16], dir_z[16], time[16];
    float tfar[16];
    unsigned int mask[16], id[16], flags[16];
} twin_rtc_ray16;

typedef struct __attribute__((aligned(64))) {
    float ng_x[16], ng_y[16], ng_z[16], u[16], v[16];
    unsigned int prim_id[16], geom_id[16];
    unsigned int inst[32][16]; /* instID[L][16] (and instPrimID) of any build */
} twin_rtc_hit16;

typedef struct {
    twin_rtc_ray16 ray;
    twin_rtc_hit16 hit;
} twin_rtc_rayhit16;

typedef void *twin_rtc_device;
typedef void *twin_rtc_scene;
typedef void *twin_rtc_geometry;

/* the bound entry points (NULL until embree_open) */
static struct {
    twin_rtc_device (*new_device)(const char *);
    int (*get_device_error)(twin_rtc_device);
    twin_rtc_scene (*new_scene)(twin_rtc_device);
    void (*set_scene_flags)(twin_rtc_scene, int);
    void (*commit_scene)(twin_rtc_scene);
    void (*release_scene)(twin_rtc_scene);
    twin_rtc_geometry (*new_geometry)(twin_rtc_device, int);
    void *(*set_new_geometry_buffer)(twin_rtc_geometry, int, unsigned, int, size_t, size_t);
    void (*commit_geometry)(twin_rtc_geometry);
    unsigned (*attach_geometry)(twin_rtc_scene, twin_rtc_geometry);
    void (*release_geometry)(twin_rtc_geometry);
    void (*intersect1)(twin_rtc_scene, twin_rtc_rayhit *, void *);
    void (*occluded1)(twin_rtc_scene, twin_rtc_ray *, void *);
    void (*occluded16)(const int *, twin_rtc_scene, twin_rtc_ray16 *, void *);
    void (*intersect16)(const int *, twin_rtc_scene, twin_rtc_rayhit16 *, void *);
    twin_rtc_device device;
} twin_rtc;

/* bind the library at path and make a device: NULL, or what went wrong */
static const char *twin_rtc_open(const char *path)
{
    if (twin_rtc.device)
        return NULL;
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib)
        return dlerror();
#define TWIN_RTC_BIND(field, name)                                                           \
    if (!(*(void **)(&twin_rtc.field) = dlsym(lib, name)))                                   \
        return "a symbol is missing: " name;
    TWIN_RTC_BIND(new_device, "rtcNewDevice")
    TWIN_RTC_BIND(get_device_error, "rtcGetDeviceError")
    TWIN_RTC_BIND(new_scene, "rtcNewScene")
    TWIN_RTC_BIND(set_scene_flags, "rtcSetSceneFlags")
    TWIN_RTC_BIND(commit_scene, "rtcCommitScene")
    TWIN_RTC_BIND(release_scene, "rtcReleaseScene")
    TWIN_RTC_BIND(new_geometry, "rtcNewGeometry")
    TWIN_RTC_BIND(set_new_geometry_buffer, "rtcSetNewGeometryBuffer")
    TWIN_RTC_BIND(commit_geometry, "rtcCommitGeometry")
    TWIN_RTC_BIND(attach_geometry, "rtcAttachGeometry")
    TWIN_RTC_BIND(release_geometry, "rtcReleaseGeometry")
    TWIN_RTC_BIND(intersect1, "rtcIntersect1")
    TWIN_RTC_BIND(occluded1, "rtcOccluded1")
    TWIN_RTC_BIND(occluded16, "rtcOccluded16")
    TWIN_RTC_BIND(intersect16, "rtcIntersect16")
#undef TWIN_RTC_BIND
    twin_rtc_device dev = twin_rtc.new_device(NULL);
    if (!dev)
        return "rtcNewDevice failed";
    twin_rtc.device = dev; /* kept for the process, as embreex keeps its own */
    return NULL;
}

/* a ray as embreex's run sets it up: origin, direction, tfar */
static inline void twin_rtc_set(twin_rtc_ray *r, float ox, float oy, float oz, float dx,
                                float dy, float dz, float tfar)
{
    r->org_x = ox;
    r->org_y = oy;
    r->org_z = oz;
    r->tnear = 0.0f;
    r->dir_x = dx;
    r->dir_y = dy;
    r->dir_z = dz;
    r->time = 0.0f;
    r->tfar = tfar;
    r->mask = 0xFFFFFFFFu;
    r->id = 0;
    r->flags = 0;
}

/* the face a ray meets first and its distance (embreex INTERSECT): face −1 if none */
static inline int32_t twin_rtc_first(twin_rtc_scene s, float ox, float oy, float oz, float dx,
                                     float dy, float dz, float *tfar)
{
    twin_rtc_rayhit rh;
    twin_rtc_set(&rh.ray, ox, oy, oz, dx, dy, dz, TWIN_RTC_FAR);
    rh.hit.prim_id = rh.hit.geom_id = rh.hit.inst[0] = TWIN_RTC_INVALID_ID;
    twin_rtc.intersect1(s, &rh, NULL);
    *tfar = rh.ray.tfar;
    return rh.hit.prim_id == TWIN_RTC_INVALID_ID ? -1 : (int32_t)rh.hit.prim_id;
}

/* whether a surface crosses the ray before tfar (embreex OCCLUDED's 0) */
static inline int twin_rtc_blocked(twin_rtc_scene s, const float *o, const float *d,
                                   float tfar)
{
    twin_rtc_ray r;
    twin_rtc_set(&r, o[0], o[1], o[2], d[0], d[1], d[2], tfar);
    twin_rtc.occluded1(s, &r, NULL);
    return r.tfar < 0;
}

/* lane i of a 16-ray packet set up as twin_rtc_set sets a single ray */
static inline void twin_rtc_lane(twin_rtc_ray16 *r, int i, float ox, float oy, float oz,
                                 float dx, float dy, float dz, float tfar)
{
    r->org_x[i] = ox;
    r->org_y[i] = oy;
    r->org_z[i] = oz;
    r->tnear[i] = 0.0f;
    r->dir_x[i] = dx;
    r->dir_y[i] = dy;
    r->dir_z[i] = dz;
    r->time[i] = 0.0f;
    r->tfar[i] = tfar;
    r->mask[i] = 0xFFFFFFFFu;
    r->id[i] = 0;
    r->flags[i] = 0;
}

/* a packet whose rays are set (valid lanes −1): rtcIntersect16, then the first face (−1:
 * none) and the distance of lanes i < n, as twin_rtc_first gives them ray by ray */
static inline void twin_rtc_hits16(twin_rtc_scene s, const int *valid, twin_rtc_rayhit16 *r,
                                   int n, int32_t *face, float *tfar)
{
    for (int i = 0; i < 16; i++)
        r->hit.prim_id[i] = r->hit.geom_id[i] = r->hit.inst[0][i] = TWIN_RTC_INVALID_ID;
    twin_rtc.intersect16(valid, s, r, NULL);
    for (int i = 0; i < n; i++) {
        face[i] = r->hit.prim_id[i] == TWIN_RTC_INVALID_ID ? -1 : (int32_t)r->hit.prim_id[i];
        tfar[i] = r->ray.tfar[i];
    }
}

/* the first face (−1: none) and its distance of rays i < n ≤ 16 from o, d (3 floats each):
 * one rtcIntersect16 packet, twin_rtc_first ray by ray */
static inline void twin_rtc_first16(twin_rtc_scene s, int n, const float *o, const float *d,
                                    int32_t *face, float *tfar)
{
    twin_rtc_rayhit16 r;
    int valid[16];
    for (int i = 0; i < 16; i++) {
        const int j = i < n ? i : 0;
        valid[i] = i < n ? -1 : 0;
        twin_rtc_lane(&r.ray, i, o[3 * j], o[3 * j + 1], o[3 * j + 2], d[3 * j], d[3 * j + 1],
                      d[3 * j + 2], TWIN_RTC_FAR);
    }
    twin_rtc_hits16(s, valid, &r, n, face, tfar);
}

/* blocked[i] for rays i < n ≤ 16 of o, d (3 floats each) and tfar where go[i] (else 0):
 * one rtcOccluded16 packet, the answers of twin_rtc_blocked ray by ray */
static inline void twin_rtc_blocked16(twin_rtc_scene s, int n, const float *o,
                                      const float *d, const float *tfar,
                                      const unsigned char *go, unsigned char *blocked)
{
    twin_rtc_ray16 r;
    int valid[16];
    for (int i = 0; i < 16; i++) {
        const int j = i < n ? i : 0;
        valid[i] = (i < n && go[i]) ? -1 : 0;
        twin_rtc_lane(&r, i, o[3 * j], o[3 * j + 1], o[3 * j + 2], d[3 * j], d[3 * j + 1],
                      d[3 * j + 2], tfar[j]);
    }
    twin_rtc.occluded16(valid, s, &r, NULL);
    for (int i = 0; i < n; i++)
        blocked[i] = go[i] && r.tfar[i] < 0;
}

#endif
