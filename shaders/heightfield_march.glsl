// The techniques the paper compares extrusion mapping with (its Table 2 and Figure 5), each with
// its own standard refinement. They read the shape as a height field of depths: 0 in the shape,
// 1 outside (the shape channel as stored, nearest: the same solid extrusion mapping draws; a
// bilinear read would turn each wall into a texel-wide ramp no step count can remove), in the same map space as
// extrusion_march.glsl (x, y in map units, z from 0 at the polygon to 1 at the depth). Compiled
// only for the technique a preview asks for (FEATURE_TECHNIQUE, one of the TECHNIQUE_* codes).
//
// - relief mapping (Policarpo et al. 2005): a linear search in u_max_steps equal steps of depth,
//   then binary search between the last two samples;
// - parallax occlusion mapping (Tatarchuk 2006): the same linear search, then one secant
//   (line-line) intersection between the last two samples;
// - cone step mapping (Dummer 2006): steps to the surface of the empty cone standing on each
//   texel. For a height field of full-depth prisms the widest empty cone over a floor texel has
//   the radius of its distance to the shape at the top, so the cone ratio (texels per unit of
//   depth) is the stored distance B, narrowed for the texel's extent: the cone map is the
//   extrusion map's own channel. Rays that run out of steps are hits only next to the shape.
// - relaxed cone stepping (Policarpo and Oliveira 2007): wider cones that a ray leaving their
//   apex crosses the surface at most once in (extrutool.baking.cones bakes them: the distance to the
//   far side of the first prism met, the least over directions), so a step may land inside the
//   solid; then binary search.
//
// The same domain exits as the extrusion march (floor, UV square), so what differs is the
// stepping alone; a hit counts where the surface it lands on is the shape's top or wall (the
// floor around the shape is see-through, as in extrusion mapping). Loops are bounded by
// MAX_STEPS_LIMIT; the refinements have fixed counts.

const int BINARY_STEPS = 6;  // relief mapping's usual binary search
#if FEATURE_TECHNIQUE == TECHNIQUE_RELAXED_CONE
uniform sampler2D u_relaxed_cones;  // relaxed cone ratios in texels per unit of depth (extrutool.baking.cones)
#endif

// The height field: depth 0 in the shape, 1 outside, read from the shape channel as stored
// (nearest), so every technique marches the same solid extrusion mapping draws.
float depth_at(vec2 p, vec2 sample_limit) {
    return map_at(p, sample_limit).a >= 0.5 ? 0.0 : 1.0;
}

MarchHit heightfield_march(vec3 origin, vec3 ray, vec2 domain_lo, vec2 domain_hi) {
    MarchHit hit = no_hit(origin);  // its gradient is unused: normals are read at the hit
    if (ray.z <= 0.0) {
        return hit;
    }
    vec2 sample_limit = domain_hi - 0.5 / u_map_size;
    if (depth_at(origin.xy, sample_limit) <= origin.z) {
        hit.found = hit.top = true;  // the entry point is on the shape's top face
        return hit;
    }
    float s_floor = (1.0 - origin.z) / ray.z;
    float s_end = min(s_floor, box_exit(origin.xy, ray.xy, domain_lo, domain_hi));
    int steps = max(u_max_steps, 1);
    float s_prev = 0.0;
    float gap_prev = 1.0 - origin.z;  // surface depth minus ray depth: > 0 above the surface
    float s = 0.0;
    float gap = gap_prev;
    bool below = false;
#if FEATURE_TECHNIQUE == TECHNIQUE_CONE || FEATURE_TECHNIQUE == TECHNIQUE_RELAXED_CONE
    float speed = max(length(ray.xy * u_map_size), 1e-20);  // texels per unit of s
    float d = HUGE;
#else
    float delta = s_floor / float(steps);  // equal steps of depth: the last sample is on the floor
#endif
    for (int i = 0; i < MAX_STEPS_LIMIT; ++i) {
        if (i >= steps) {
            break;
        }
#ifdef MARCH_COUNTS_STEPS
        hit.steps = i + 1;
#endif
        s_prev = s;
        gap_prev = gap;
#if FEATURE_TECHNIQUE == TECHNIQUE_CONE || FEATURE_TECHNIQUE == TECHNIQUE_RELAXED_CONE
        vec3 here = origin + s * ray;
        vec2 texel_position = here.xy * TEXELS_PER_UNIT;
        float off_centre = length(texel_position - (floor(texel_position) + 0.5));
        d = map_at(here.xy, sample_limit).b * u_max_distance;
#if FEATURE_TECHNIQUE == TECHNIQUE_RELAXED_CONE
        float cone = textureLod(u_relaxed_cones, min(here.xy, sample_limit), 0.0).r;
#else
        float cone = d;
#endif
        // Over full-depth prisms a cone of ratio c (texels per unit of depth) standing on a floor
        // point reaches the ray where s * speed = c * (1 - z - s * ray.z); the stored distance is
        // between texel centres, so the cone is narrowed to be safe anywhere in the texel.
        cone = max(cone - off_centre - HALF_DIAGONAL - u_distance_slack, 0.0);
        s = min(s + cone * gap / (speed + cone * ray.z) + 1e-4 / speed, s_end);
#else
        s = min(s + delta, s_end);
#endif
        vec3 p = origin + s * ray;
        float surface = depth_at(p.xy, sample_limit);
        gap = surface - p.z;
        if (gap <= 0.0) {
            below = surface < 0.5;  // in a shape column; under a floor texel it is the floor: no hit
            break;
        }
        if (s >= s_end) {
            break;  // the floor or the domain's side: nothing was hit
        }
    }
    if (!below) {
#if FEATURE_TECHNIQUE == TECHNIQUE_CONE || FEATURE_TECHNIQUE == TECHNIQUE_RELAXED_CONE
        // Out of steps while closing in on a wall: a hit only next to the shape, the same rule
        // as extrusion mapping's (never in mid-air).
        if (s < s_end && d < ACCEPT_TEXELS) {
            hit.found = true;
            hit.p = origin + s * ray;
            hit.p.xy = min(hit.p.xy, sample_limit);
            hit.outside = hit.p;
        }
#endif
        return hit;
    }
#if FEATURE_TECHNIQUE == TECHNIQUE_RELIEF || FEATURE_TECHNIQUE == TECHNIQUE_RELAXED_CONE
    float s_above = s_prev;
    float s_under = s;
    for (int k = 0; k < BINARY_STEPS; ++k) {
        float mid = 0.5 * (s_above + s_under);
        vec3 q = origin + mid * ray;
        if (q.z >= depth_at(q.xy, sample_limit)) {
            s_under = mid;
        } else {
            s_above = mid;
        }
    }
    s = s_under;
    s_prev = s_above;
#elif FEATURE_TECHNIQUE == TECHNIQUE_POM
    // The secant between the last two samples' gaps (no new reads).
    float t = gap_prev - gap > 0.0 ? gap_prev / (gap_prev - gap) : 1.0;
    s = mix(s_prev, s, clamp(t, 0.0, 1.0));
#endif
    hit.found = true;
    hit.p = origin + s * ray;
    hit.p.xy = min(hit.p.xy, sample_limit);
    hit.outside = origin + s_prev * ray;
    return hit;
}
