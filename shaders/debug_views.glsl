// Colour ramps for the debug views (preview --debug).

// Iterations from 0 (dark blue) through green and yellow to the step budget (white): a
// step-count heat map on which a slow region stands out at a glance.
vec3 heat(float t) {
    t = clamp(t, 0.0, 1.0);
    vec3 cold = vec3(0.05, 0.05, 0.4);
    vec3 mid = vec3(0.1, 0.8, 0.2);
    vec3 hot = vec3(1.0, 0.9, 0.1);
    return t < 0.25 ? mix(cold, mid, t * 4.0) : (t < 0.6 ? mix(mid, hot, (t - 0.25) / 0.35) : mix(hot, vec3(1.0), (t - 0.6) / 0.4));
}
