#include "core/query.h"

#include <embree3/rtcore.h>

namespace splitray {

namespace {

RTCRay to_rtc(const Ray& r) {
  RTCRay out;
  out.org_x = r.org.x;
  out.org_y = r.org.y;
  out.org_z = r.org.z;
  out.dir_x = r.dir.x;
  out.dir_y = r.dir.y;
  out.dir_z = r.dir.z;
  out.tnear = r.tnear;
  out.tfar = r.tfar;
  out.time = 0.0f;
  out.mask = 0xFFFFFFFFu;
  out.id = 0;
  out.flags = 0;
  return out;
}

// Lane k of a packet: to_rtc(rays[k]), or an unused lane past the end (valid[k] = 0).
void fill_packet(std::span<const Ray> rays, int (&valid)[8], RTCRay8& out) {
  static_assert(kPacketSize == 8);
  for (int k = 0; k < 8; ++k) {
    const bool used = static_cast<std::size_t>(k) < rays.size();
    valid[k] = used ? -1 : 0;
    const RTCRay r = to_rtc(used ? rays[k] : Ray{});
    out.org_x[k] = r.org_x;
    out.org_y[k] = r.org_y;
    out.org_z[k] = r.org_z;
    out.dir_x[k] = r.dir_x;
    out.dir_y[k] = r.dir_y;
    out.dir_z[k] = r.dir_z;
    out.tnear[k] = r.tnear;
    out.tfar[k] = r.tfar;
    out.time[k] = r.time;
    out.mask[k] = r.mask;
    out.id[k] = r.id;
    out.flags[k] = r.flags;
  }
}

RTCIntersectContext coherent_context() {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  return ctx;
}

}  // namespace

std::optional<Hit> intersect(RTCScene scene, const Ray& ray) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  rh.ray = to_rtc(ray);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::nullopt;
  return Hit{rh.ray.tfar, rh.hit.instID[0], rh.hit.primID, rh.hit.u, rh.hit.v};
}

bool occluded(RTCScene scene, const Ray& ray) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay r = to_rtc(ray);
  rtcOccluded1(scene, &ctx, &r);
  return r.tfar < 0.0f;
}

void intersect_packet(RTCScene scene, std::span<const Ray> rays, std::span<std::optional<Hit>> hits) {
  RTCIntersectContext ctx = coherent_context();
  alignas(32) int valid[8];
  alignas(32) RTCRayHit8 rh;
  fill_packet(rays, valid, rh.ray);
  for (int k = 0; k < 8; ++k) {
    rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
  }
  rtcIntersect8(valid, scene, &ctx, &rh);
  for (std::size_t k = 0; k < rays.size(); ++k)
    hits[k] = rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID
                  ? std::nullopt
                  : std::optional<Hit>(Hit{rh.ray.tfar[k], rh.hit.instID[0][k], rh.hit.primID[k], rh.hit.u[k], rh.hit.v[k]});
}

std::uint32_t occluded_packet(RTCScene scene, std::span<const Ray> rays) {
  RTCIntersectContext ctx = coherent_context();
  alignas(32) int valid[8];
  alignas(32) RTCRay8 r;
  fill_packet(rays, valid, r);
  rtcOccluded8(valid, scene, &ctx, &r);
  std::uint32_t blocked = 0;
  for (std::size_t k = 0; k < rays.size(); ++k)
    if (r.tfar[k] < 0.0f) blocked |= std::uint32_t{1} << k;
  return blocked;
}

}  // namespace splitray
