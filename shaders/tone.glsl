// The tone curves (TONE_CURVE 1 and 2, ToneCurve::shader_code), included by build.rs in
// mesh.frag and sky.frag: toneCurve(linear colour) into [0, 1].

#if TONE_CURVE == 1
// Khronos PBR Neutral (KhronosGroup/ToneMapping, PBR_Neutral): colours in [0.08, 0.8] lose
// 0.04 (the f0 of ior 1.5), brighter ones roll off towards white with no hue shift.
vec3 toneCurve(vec3 color) {
    const float startCompression = 0.8 - 0.04;
    const float desaturation = 0.15;
    float x = min(color.r, min(color.g, color.b));
    float offset = x < 0.08 ? x - 6.25 * x * x : 0.04;
    color -= offset;
    float peak = max(color.r, max(color.g, color.b));
    // Both sides computed and one chosen: lavapipe runs a branch's sides masked anyway.
    const float d = 1.0 - startCompression;
    float newPeak = 1.0 - d * d / (peak + d - startCompression);
    float g = 1.0 - 1.0 / (desaturation * (peak - newPeak) + 1.0);
    vec3 compressed = mix(color * (newPeak / peak), vec3(newPeak), g);
    return peak < startCompression ? color : compressed;
}
#elif TONE_CURVE == 2
// ACES, Stephen Hill's fit (BakingLab ACES.hlsl) as the Khronos sample viewer runs it, with
// its exposure boost (divide by 0.6 first). The matrices are sRGB to ACEScg with the RRT's
// saturation, and back with the ODT's (column-major here).
vec3 toneCurve(vec3 color) {
    const mat3 acesInput = mat3(0.59719, 0.07600, 0.02840,
                                0.35458, 0.90834, 0.13383,
                                0.04823, 0.01566, 0.83777);
    const mat3 acesOutput = mat3(1.60475, -0.10208, -0.00327,
                                 -0.53108, 1.10813, -0.07276,
                                 -0.07367, -0.00605, 1.07602);
    vec3 c = acesInput * (color / 0.6);
    c = (c * (c + 0.0245786) - 0.000090537) / (c * (0.983729 * c + 0.4329510) + 0.238081);
    return clamp(acesOutput * c, 0.0, 1.0);
}
#endif
