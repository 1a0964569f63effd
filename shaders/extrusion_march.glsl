// Per-pixel extrusion march (Halli et al., section 4.1), in map space:
//   x, y in map repetitions (one unit = one copy of the map), z in [0, 1] from the polygon
//   (z = 0) down to the extrusion depth (z = 1). The shape is a solid prism over that range.
//
// What the paper leaves out, done here (docs/rendering.md says why each one is needed):
// - Step size in texels: a step of d texels along a ray whose xy moves |(W*ray.x, H*ray.y)|
//   texels per unit of s. This is the paper's elliptical rectification for non-square maps in
//   its general form, and it never divides by |V_xy| unguarded.
// - Exits computed up front (floor z = 1 and the domain box); a ray that cannot reach a wall
//   before the exit stops at once, which also settles vertical rays (|V_xy| = 0).
// - Conservative steps: B holds the distance d_c between texel *centres*. A point x in a texel
//   with centre c is at least d_c - |x - c| - sqrt(2)/2 from every shape texel's square (the
//   shape as the nearest-sampled A channel draws it), so that is the step, less the slack of
//   approximate bake methods (4SED, sub-pixel estimates). Near a wall, where that bound is
//   small, the ray still leaves its current texel, which was just sampled outside the shape:
//   no step is shorter than the way out of it. So the march visits every texel the ray
//   crosses there (it cannot clip past a corner) and never stalls; its first sample inside the
//   shape is within a nudge (0.01 texel) of the wall, so it needs no refinement. Outward level
//   sets are crossed in coarser steps and refined by bisection (FEATURE_REFINE).
// - A ray that runs out of steps is a hit only within ACCEPT_TEXELS of the shape.
// Every loop has a compile-time bound; samples use explicit LOD (no derivatives in loops).

uniform sampler2D u_map_nearest;  // the extrusion map, nearest filtering: shape and distance
uniform sampler2D u_map_linear;   // the same map, bilinear: wall normals
uniform vec2 u_map_size;          // W, H in texels
uniform float u_max_distance;     // texels that B = 1 stands for
uniform int u_max_steps;          // step budget (<= MAX_STEPS_LIMIT)
uniform float u_distance_slack;   // texels a stored distance may overestimate (by bake method)

const float HALF_DIAGONAL = 0.70710678;
const float ACCEPT_TEXELS = 2.0;
const float HUGE = 1e30;

// Map units to texels. A square map needs one scale; FEATURE_NON_SQUARE (W != H) scales x and y
// each by its own texel count: the paper's elliptical rectification.
#ifdef FEATURE_NON_SQUARE
#define TEXELS_PER_UNIT u_map_size
#else
#define TEXELS_PER_UNIT u_map_size.x
#endif


#ifdef FEATURE_OUTWARD
// Outward extrusion (paper 4.3): the solid is where the bilinearly interpolated distance is at
// most u_outward texels, a smooth level set with rounded convex corners. A bilinear field of
// 1-Lipschitz samples changes by at most sqrt(2) per texel, so level / sqrt(2) is a safe step;
// the predicate varies inside a texel, so the minimum step is a quarter texel, not a texel exit.
uniform float u_outward;
uniform bool u_map_repeats;  // the map's edges wrap (tiled or tileable), else they clamp
const float SQRT2 = 1.41421356;
const float MIN_OUTWARD_STEP = 0.25;

// 8-bit maps store distances floored to a level (max_distance / 255): a stored outside distance
// lies up to a level below the true one, so the level set would sit up to a level too far out.
// Half a level back centres it (u_level_bias texels; 0 for float maps, whose levels are
// negligible). Shape texels store exactly 0 and get no bias: a width below half a level must
// still leave the shape itself solid.
uniform float u_level_bias;

// Bilinear interpolation in float, here, not by the texture unit: filtering hardware weighs
// texels with fixed-point fractions (8 bits or fewer), so where the level set crosses a texel,
// and with it the outline of every outward extrusion, would depend on the driver (measured with
// extrutool bench goldens: 1.5-2% of pixels visibly different between llvmpipe and softpipe).
// Texels are indexed within the copy of the map that p lies in (UVs may sit in any unit
// square); across its edges they wrap when the map repeats, else they clamp. The corner texels
// lie in [-1, size]: wrapping is one conditional add or subtract (no float mod(), which may round
// k * size mod size to size where division is by reciprocal; no integer %, which CPU rasterisers
// cannot vectorise).
float outward_distance(vec2 p, vec2 sample_limit) {
    vec2 q = min(p, sample_limit);
    vec2 texel = (q - floor(q)) * u_map_size - 0.5;
    vec2 lo = floor(texel);
    vec2 f = texel - lo;
    ivec2 size = ivec2(u_map_size);
    ivec2 a = ivec2(lo);
    ivec2 b = a + 1;
    if (u_map_repeats) {
        a += ivec2(lessThan(a, ivec2(0))) * size;
        b -= ivec2(greaterThanEqual(b, size)) * size;
    } else {
        a = max(a, ivec2(0));
        b = min(b, size - 1);
    }
    vec4 stored = vec4(texelFetch(u_map_nearest, a, 0).b, texelFetch(u_map_nearest, ivec2(b.x, a.y), 0).b,
                       texelFetch(u_map_nearest, ivec2(a.x, b.y), 0).b, texelFetch(u_map_nearest, b, 0).b);
    vec4 d = stored * u_max_distance + step(1e-6, stored) * u_level_bias;
    return mix(mix(d.x, d.y, f.x), mix(d.z, d.w, f.x), f.y);
}

float outward_level(vec2 p, vec2 sample_limit) {
    return outward_distance(p, sample_limit) - u_outward;
}
#endif

uniform vec2 u_tiles;  // map repetitions over the unit UV square

struct MarchHit {
    bool found;
    bool top;     // hit the top face at the entry point: shade with the polygon normal
    vec3 p;       // hit point in map space
    vec3 outside; // the last point known to be outside the shape, just before the hit
    int steps;    // march iterations taken (counted only when MARCH_COUNTS_STEPS)
    vec2 gradient;  // the stored gradient of the last texel read (kept only with FEATURE_TEXEL_NORMALS)
    bool on_floor;  // FEATURE_FLOOR: the ray met the floor at z = 1
    bool on_rim;    // FEATURE_FLOOR: the ray met the rim on the domain's (or its chart's) edge
    vec2 rim_gradient;  // the rim's outward normal in texels (a unit vector), facing back into the domain
};

MarchHit no_hit(vec3 origin) {
    return MarchHit(false, false, origin, origin, 0, vec2(0.5), false, false, vec2(0.0));  // gradient 0.5: zero
}

#ifdef FEATURE_CHARTS
// The chart map (docs/rendering.md, "Floors, engraving and charts"): per texel of UV space, the
// chart's number + 1 in R + 256 G (0: no chart), and in B the distance in texels, floored, to the
// nearest texel centre of another number. Read exactly (texelFetch): numbers do not filter.
uniform sampler2D u_chart_map;
uniform vec2 u_chart_size;  // texels

struct ChartTexel {
    float chart;  // the chart's number + 1; 0 outside every chart
    float safe;   // chart texels the point is at least from another chart's texels
};

// Where the distance to the chart's edge grows, in chart texels per texel, from the texels of
// this chart alone (across its edge another chart's distances grow the other way): one-sided
// differences towards the neighbours that are this chart's.
vec2 chart_edge_gradient(vec2 uv, float chart) {
    ivec2 texel = ivec2(min(floor(clamp(uv, 0.0, 1.0) * u_chart_size), u_chart_size - 1.0));
    ivec2 last = ivec2(u_chart_size) - 1;
    vec4 here = texelFetch(u_chart_map, texel, 0) * 255.0;
    vec2 gradient = vec2(0.0);
    for (int axis = 0; axis < 2; ++axis) {
        ivec2 step_to = axis == 0 ? ivec2(1, 0) : ivec2(0, 1);
        vec4 ahead = texelFetch(u_chart_map, clamp(texel + step_to, ivec2(0), last), 0) * 255.0;
        vec4 behind = texelFetch(u_chart_map, clamp(texel - step_to, ivec2(0), last), 0) * 255.0;
        bool ahead_ours = floor(ahead.r + 0.5) + 256.0 * floor(ahead.g + 0.5) == chart;
        bool behind_ours = floor(behind.r + 0.5) + 256.0 * floor(behind.g + 0.5) == chart;
        float slope = ahead_ours && behind_ours ? 0.5 * (ahead.b - behind.b)
                    : (ahead_ours ? ahead.b - here.b : (behind_ours ? here.b - behind.b : 0.0));
        gradient[axis] = slope;
    }
    return gradient;
}

ChartTexel chart_at(vec2 uv) {
    vec2 q = clamp(uv, 0.0, 1.0) * u_chart_size;
    vec2 texel = min(floor(q), u_chart_size - 1.0);
    vec4 stored = texelFetch(u_chart_map, ivec2(texel), 0) * 255.0;
    float chart = floor(stored.r + 0.5) + 256.0 * floor(stored.g + 0.5);
    // As for the map's distance: the point lies up to |q - c| from its texel's centre, and another
    // chart's texel square reaches half a diagonal towards it.
    float safe = floor(stored.b + 0.5) - length(q - texel - 0.5) - HALF_DIAGONAL;
    return ChartTexel(chart, safe);
}
#endif

// Ray parameters at which a point moving from p along dir crosses the box [lo, hi]'s far edge
// on each axis (HUGE along an axis it does not move on).
vec2 box_exits(vec2 p, vec2 dir, vec2 lo, vec2 hi) {
    vec2 edge = mix(lo, hi, step(0.0, dir));
    return vec2(dir.x != 0.0 ? (edge.x - p.x) / dir.x : HUGE,
                dir.y != 0.0 ? (edge.y - p.y) / dir.y : HUGE);
}

// Ray parameter at which a point moving from p along dir leaves the box [lo, hi].
float box_exit(vec2 p, vec2 dir, vec2 lo, vec2 hi) {
    vec2 t = box_exits(p, dir, lo, hi);
    return max(min(t.x, t.y), 0.0);
}

// How far past the first of two edge crossings (ray parameters ``exits``) a step goes: a nudge,
// but never past the other crossing. Leaving near a corner, a whole nudge would cross both edges
// and skip the cell between them (a hundredth of a texel of wall: many pixels where a texel
// covers hundreds); half the gap lands in that cell, and the floor (a 64th of the nudge) keeps a
// ray through the corner itself moving.
float past_first_edge(vec2 exits, float nudge) {
    float first = max(min(exits.x, exits.y), 0.0);
    return first + min(nudge, max(0.5 * (max(exits.x, exits.y) - first), nudge / 64.0));
}

// The map texel at p, never across the domain's far edge: the sampler repeats, and at exactly
// domain_hi it would read the opposite border's texels.
vec4 map_at(vec2 p, vec2 sample_limit) {
    return textureLod(u_map_nearest, min(p, sample_limit), 0.0);
}

// March from origin (z in [0, 1]) along ray until the shape, or until the ray leaves the volume
// through the floor (ray.z > 0), the top (ray.z < 0: a shadow ray on its way to the light) or
// the domain's sides.
// accept_exhausted: whether a ray that runs out of steps next to a wall counts as a hit (view
// rays: yes, the wall is there; shadow rays: no, an unfinished march proves no blocker).
//
// With FEATURE_FLOOR the floor at z = 1 and the rim on the domain's edges are solid too: a view ray
// (accept_exhausted) that leaves the volume lands on one of them, and a shadow ray that leaves
// through the sides below the surface is blocked by the rim.
MarchHit march(vec3 origin, vec3 ray, vec2 domain_lo, vec2 domain_hi, bool accept_exhausted) {
    MarchHit hit = no_hit(origin);
    if (ray.z == 0.0) {
        return hit;  // along the surface: never enters the volume
    }
    vec2 start = origin.xy;
    float speed = max(length(ray.xy * TEXELS_PER_UNIT), 1e-20);
    float s_layer = ray.z > 0.0 ? (1.0 - origin.z) / ray.z : origin.z / -ray.z;
    float s_box = box_exit(start, ray.xy, domain_lo, domain_hi);
    float s_end = min(s_layer, s_box);
#ifdef FEATURE_CHARTS
    // The chart this ray started in; 0 (no chart: a fragment in the padding) checks nothing.
    vec2 chart_square = floor(domain_lo / u_tiles + 0.5);  // the UV unit square the domain is
    float own_chart = chart_at(start / u_tiles - chart_square).chart;
    float chart_speed = max(length(ray.xy / u_tiles * u_chart_size), 1e-20);  // chart texels per unit of s
    bool left_chart = false;
#endif
    vec2 sample_limit = domain_hi - 0.5 / u_map_size;
    float nudge = 0.01 / speed;  // a hundredth of a texel: enough to land in the next copy

    float s = 0.0;
    float s_outside = 0.0;  // last parameter known to be outside the shape
    float d = HUGE;
    bool exhausted = true;
#ifndef FEATURE_OUTWARD
    // The way out of the current texel, per texel of position, is a multiply by this (hoisted:
    // the loop divides by nothing), towards the texel's far side along the ray.
    vec2 dir = ray.xy * TEXELS_PER_UNIT;  // texels per unit of s
    // Clamped: the reciprocal of a denormal is infinite, and infinity times a texel edge the ray
    // sits exactly on would be NaN (box_exit's division gave 0 there).
    vec2 inverse_dir = clamp(vec2(dir.x != 0.0 ? 1.0 / dir.x : HUGE, dir.y != 0.0 ? 1.0 / dir.y : HUGE), -HUGE, HUGE);
    vec2 far_side = step(0.0, dir);
#endif
    for (int i = 0; i < MAX_STEPS_LIMIT; ++i) {
        if (i >= u_max_steps) {
            break;
        }
#ifdef MARCH_COUNTS_STEPS
        hit.steps = i + 1;
#endif
        vec3 p = origin + s * ray;
#ifdef FEATURE_CHARTS
        // Another chart's part of the map says nothing about this surface: the ray has left it,
        // as if through the domain's side.
        ChartTexel here = chart_at(p.xy / u_tiles - chart_square);
        if (own_chart > 0.0 && here.chart != own_chart) {
            left_chart = true;
            exhausted = false;
            break;
        }
#endif
#ifdef FEATURE_OUTWARD
        d = outward_level(p.xy, sample_limit);
        bool inside = d <= 0.0;
#else
        vec4 texel = map_at(p.xy, sample_limit);
        bool inside = texel.a >= 0.5;
        d = texel.b * u_max_distance;
#ifdef FEATURE_TEXEL_NORMALS
        // The wall's normal, if this is where the ray meets it (or, out of steps, the last texel
        // sampled, one step short of the wall): the texel holds it already, no second read.
        hit.gradient = texel.rg;
#endif
#endif
        if (inside) {
            hit.found = true;
            hit.top = (i == 0);
            exhausted = false;
            break;
        }
        s_outside = s;
#ifdef FEATURE_OUTWARD
        // Stored levels are floored (one 8-bit level is max_distance/255), so neighbouring samples
        // may differ by a level more than the true distance: the field's slope stays below
        // sqrt(2) * (1 + max_distance/255) texels per texel.
        float safe = max(d - u_distance_slack, 0.0) / (SQRT2 * (1.0 + u_max_distance / 255.0));
#else
        vec2 texel_position = p.xy * TEXELS_PER_UNIT;
        vec2 texel_lo = floor(texel_position);
        float safe = d - length(texel_position - texel_lo - 0.5) - HALF_DIAGONAL - u_distance_slack;
#endif
#ifdef FEATURE_CHARTS
        if (own_chart > 0.0) {
            safe = min(safe, here.safe * speed / chart_speed);  // never past the chart's edge
        }
#endif
        if (s >= s_end) {
            exhausted = false;  // left the volume
            break;
        }
        // How far this sample's distance can be trusted: to the exit, or, for a map that is not
        // periodic, to the edge of the copy it was read in (it knows nothing of its neighbours).
#ifdef FEATURE_TILED
        vec2 cell = floor(p.xy);
        vec2 copy_exits = box_exits(p.xy, ray.xy, cell, cell + 1.0);
        float s_limit = min(s_end, s + max(min(copy_exits.x, copy_exits.y), 0.0));
        float s_past = min(s + past_first_edge(copy_exits, nudge), s_end);  // just into the next copy
        if (safe >= speed * (s_limit - s)) {
            if (s_limit >= s_end) {
                exhausted = false;  // no wall is reachable before the ray leaves the volume
                break;
            }
            s = s_past;  // this copy is empty along the ray: on to the next
            continue;
        }
        float s_next = s_past;
#else
        if (safe >= speed * (s_end - s)) {
            exhausted = false;  // no wall is reachable before the ray leaves the volume
            break;
        }
        float s_next = s_end;
#endif
#ifdef FEATURE_OUTWARD
        // Never longer than half the outward width, so a grown hair-thin line cannot be skipped.
        float least = min(MIN_OUTWARD_STEP, max(0.5 * u_outward, 0.02)) / speed;
#else
        vec2 to_edge = (texel_lo + far_side - texel_position) * inverse_dir;
        float least = past_first_edge(to_edge, nudge);
#endif
        s = min(s + max(safe / speed, least), s_next);
    }

    if (!hit.found) {
        if (accept_exhausted && exhausted && d < ACCEPT_TEXELS) {
            hit.found = true;  // out of budget right next to a wall: call it the wall
            hit.p = origin + s * ray;
            hit.p.xy = min(hit.p.xy, sample_limit);
            // s itself was never sampled (the budget ran out first): the last sample outside
            // is s_outside, where a shadow ray may start.
            hit.outside = origin + s_outside * ray;
        }
#ifdef FEATURE_FLOOR
#ifdef FEATURE_CHARTS
        else if (left_chart) {
            // The chart's edge is a rim, between the last sample in the chart and this one,
            // facing into the chart: up the chart map's distance to the edge, which is a covector
            // in chart texels, taken into map texels (chart texels per map texel: chart size over
            // tiles times map size). Back along the ray where the distance is flat (a chart a
            // few texels wide).
            hit.found = true;
            hit.on_rim = true;
            hit.p = origin + s_outside * ray;
            hit.outside = hit.p;
            vec2 into = chart_edge_gradient(hit.p.xy / u_tiles - chart_square, own_chart)
                        * u_chart_size / (u_tiles * u_map_size);
            vec2 across = ray.xy * TEXELS_PER_UNIT;
            hit.rim_gradient = dot(into, into) > 0.0 ? normalize(into)
                             : (dot(across, across) > 0.0 ? -normalize(across) : vec2(0.0));
        }
#endif
        else if (accept_exhausted || (!exhausted && s_box < s_layer)) {
            // A view ray that met no shape, or ran out of steps far from one, meets the floor or
            // the rim where it leaves the volume; a shadow ray leaving through the side below the
            // surface is stopped by the rim.
            hit.found = true;
            hit.p = origin + s_end * ray;
            if (s_box < s_layer) {
                hit.on_rim = true;
                hit.outside = hit.p;
                // The side the ray leaves through, the axis whose exit comes first, faces back.
                vec2 t_axis = box_exits(start, ray.xy, domain_lo, domain_hi);
                hit.rim_gradient = t_axis.x <= t_axis.y ? vec2(-sign(ray.x), 0.0) : vec2(0.0, -sign(ray.y));
            } else {
                hit.on_floor = true;
                hit.p.z = 1.0;
                hit.outside = vec3(hit.p.xy, 1.0 - 1e-4);  // just above it, where shadow rays start
            }
            hit.p.xy = min(hit.p.xy, sample_limit);
        }
#endif
        return hit;
    }
    if (hit.top) {
        hit.p = origin;
        return hit;
    }

    float s_inside = s;
#ifndef FEATURE_OUTWARD
    // The texel walk enters the shape only by a texel-exit step (a distance step stops short of
    // it), so the wall is within one nudge before s: the first sample inside is the hit, and a
    // point two nudges back is outside (where shadow rays start).
    s_outside = max(s_outside, s - 2.0 * nudge);
#endif
    // Bisection between the last outside sample and the first inside one (outward level sets,
    // crossed in quarter-texel steps). Without it the hit is the first sample inside.
#ifdef FEATURE_REFINE
    // Outward level sets only (the key drops refinement otherwise). FEATURE_REFINE is the step
    // count: a constant loop, which compilers unroll (a loop bounded by a uniform cost llvmpipe
    // 2.5 times the whole outward frame, whatever the count).
    for (int k = 0; k < FEATURE_REFINE; ++k) {
        float mid = 0.5 * (s_outside + s_inside);
        bool mid_inside = outward_level((origin + mid * ray).xy, sample_limit) <= 0.0;
        if (mid_inside) {
            s_inside = mid;
        } else {
            s_outside = mid;
        }
    }
#endif
    hit.p = origin + s_inside * ray;
    hit.p.xy = min(hit.p.xy, sample_limit);
    hit.outside = origin + s_outside * ray;
    return hit;
}
