// The glTF 2.0 metallic-roughness BRDF (the specification's Appendix B) under the preview's
// lights: directional key lights and a hemisphere ambient. Every number and formula is written
// out in docs/rendering.md ("Shading: glTF materials"), which tests/brdf_reference.py evaluates
// again in numpy.

// LIGHT_COUNT is a define, not a uniform: a constant bound lets the compiler unroll the loop.
// Bounded by a uniform, the loop doubled a plain surface's frame on llvmpipe (1024x768, one
// light: 3.8-4.7 ms against 1.9-2.4 ms, measured once against the uniform-bounded loop).

uniform vec3 u_light_directions[MAX_LIGHTS];  // towards each light, world space, unit length
uniform float u_light_irradiance;             // each key light's: their shared irradiance / count
uniform float u_sky;                          // the hemisphere's radiance straight up (+Y) ...
uniform float u_ground;                       // ... and straight down

const float PI = 3.14159265;
const float MIN_ROUGHNESS = 0.03;  // a perfect mirror's lobe is a delta no pixel can show

struct Surface {
    vec3 base;        // linear base colour
    float alpha;
    float metallic;
    float roughness;
    float occlusion;  // ambient occlusion, 1: none
    vec3 emissive;    // linear, strength applied
};

vec3 hemisphere(vec3 direction) {
    return vec3(mix(u_ground, u_sky, 0.5 + 0.5 * direction.y));
}

// Karis' analytic fit of the split-sum environment BRDF (scale A and bias B on f0).
vec2 environment_brdf(float roughness, float n_dot_v) {
    vec4 r = roughness * vec4(-1.0, -0.0275, -0.572, 0.022) + vec4(1.0, 0.0425, 1.04, -0.04);
    float a = min(r.x * r.x, exp2(-9.28 * n_dot_v)) * r.x + r.y;
    return a * vec2(-1.04, 1.04) + r.zw;
}

// One key light's reflected radiance per unit irradiance, cosine included.
vec3 brdf_cosine(vec3 c_diff, vec3 f0, float alpha, vec3 n, vec3 v, vec3 l, float n_dot_v) {
    float n_dot_l = clamp(dot(n, l), 0.0, 1.0);
    if (n_dot_l <= 0.0) {
        return vec3(0.0);
    }
    vec3 h = normalize(l + v);
    float n_dot_h = clamp(dot(n, h), 0.0, 1.0);
    float v_dot_h = clamp(dot(v, h), 0.0, 1.0);
    vec3 fresnel = f0 + (1.0 - f0) * pow(1.0 - v_dot_h, 5.0);
    float a2 = alpha * alpha;
    float lobe = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
    float distribution = a2 / (PI * lobe * lobe);
    float visibility = 1.0 / ((n_dot_l + sqrt(a2 + (1.0 - a2) * n_dot_l * n_dot_l))
                              * (n_dot_v + sqrt(a2 + (1.0 - a2) * n_dot_v * n_dot_v)));
    return n_dot_l * ((1.0 - fresnel) * c_diff / PI + fresnel * distribution * visibility);
}

// The linear colour of a surface point: key lights (each times its visibility, 0 where the
// extrusion shadows it), the ambient hemisphere, emission.
vec3 shade(Surface surface, vec3 n, vec3 v, float visible[MAX_LIGHTS]) {
    float roughness = clamp(surface.roughness, MIN_ROUGHNESS, 1.0);
    float alpha = roughness * roughness;
    vec3 c_diff = surface.base * (1.0 - surface.metallic);
    vec3 f0 = mix(vec3(0.04), surface.base, surface.metallic);
    float n_dot_v = clamp(dot(n, v), 1e-4, 1.0);
    vec3 color = vec3(0.0);
    for (int i = 0; i < LIGHT_COUNT; ++i) {
        color += visible[i] * u_light_irradiance * brdf_cosine(c_diff, f0, alpha, n, v, u_light_directions[i], n_dot_v);
    }
    vec2 environment = environment_brdf(roughness, n_dot_v);
    vec3 ambient = c_diff * hemisphere(n) + hemisphere(reflect(-v, n)) * (f0 * environment.x + environment.y);
    return color + surface.occlusion * ambient + surface.emissive;
}

// The exact sRGB transfer function, linear [0, 1] in.
vec3 srgb_encode(vec3 linear) {
    vec3 c = clamp(linear, 0.0, 1.0);
    return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}
