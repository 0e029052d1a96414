# Bars proposed by `ablate --matrix paper --propose-bars` on 2026-12-17 from the store
# reports/paper/results.sqlite (matrix paper, sha256 b9958c99778ebf1f; 108 ok runs; git revisions
# of the runs: 5aaa147a5302 (8), d8515c5e9b41 (6), ed96e73d6089 (94)). Rule: per (variant, scene,
# metric), over the seeds that ran ok, a bar sits 3 seed standard deviations beyond the mean in
# the metric's bad direction (max = mean + 3σ where lower is better, min = mean − 3σ where higher
# is better), rounded outward to 4 significant digits. σ is the sample std (ddof 1), floored at 2
# % of |mean| (cost figures: 50 %) and at half a unit of the metric's last table digit, so that a
# zero spread or a single seed never puts a bar on a run's exact figure. A metric at its worst
# bound (F1 0, a distance at the clamp) gets no bar. Review before committing: a bar is a promise
# that the method does at least this well.
# Reviewed and committed 2026-12-17; check the committed store with
#   ablate --matrix paper --report-only --check tests/thresholds/paper.yaml
# (tests/test_ablations_check.py does, without rebuilding the report). The runs' three revisions
# give bit-identical metrics (reports/paper/NOTES.md). The MegaSurf variants' chamfer bars on
# thin-rods and bowl are loose because their seeds are (one seed of three keeps the bowl capped,
# the rods' prior overgrows into the sky on some seeds): docs/findings.md, "The paper matrix".
matrix: "paper"
aggregate: mean
provisional: false
bars:
  # NG+P on csg-object, seeds 0,1,2:
  #   chamfer mean 0.029676, std 0.001023, σ used 0.00102 -> max 0.03275
  #   acc mean 0.010519, std 0.0005671, σ used 0.000567 -> max 0.01223
  #   comp mean 0.048832, std 0.001669, σ used 0.00167 -> max 0.05384
  #   f1 mean 0.72824, std 0.02522, σ used 0.0252 -> min 0.6525
  #   normal_consistency mean 0.86833, std 0.0005486, σ used 0.0174 (floored) -> min 0.8162
  #   psnr mean 23.122, std 0.01848, σ used 0.462 (floored) -> min 21.73
  #   ssim mean 0.87817, std 0.0003834, σ used 0.0176 (floored) -> min 0.8254
  - variant: "NG+P"
    scene: "csg-object"
    chamfer: {max: 0.03275}
    acc: {max: 0.01223}
    comp: {max: 0.05384}
    f1: {min: 0.6525}
    normal_consistency: {min: 0.8162}
    psnr: {min: 21.73}
    ssim: {min: 0.8254}
  # NG on csg-object, seeds 0,1,2:
  #   chamfer mean 0.031237, std 0.001424, σ used 0.00142 -> max 0.03551
  #   acc mean 0.010314, std 3.93e-05, σ used 0.000206 (floored) -> max 0.01094
  #   comp mean 0.052159, std 0.00287, σ used 0.00287 -> max 0.06077
  #   f1 mean 0.73513, std 0.004331, σ used 0.0147 (floored) -> min 0.691
  #   normal_consistency mean 0.86545, std 0.001181, σ used 0.0173 (floored) -> min 0.8135
  #   psnr mean 23.013, std 0.06424, σ used 0.46 (floored) -> min 21.63
  #   ssim mean 0.87761, std 0.000725, σ used 0.0176 (floored) -> min 0.8249
  - variant: "NG"
    scene: "csg-object"
    chamfer: {max: 0.03551}
    acc: {max: 0.01094}
    comp: {max: 0.06077}
    f1: {min: 0.691}
    normal_consistency: {min: 0.8135}
    psnr: {min: 21.63}
    ssim: {min: 0.8249}
  # AG+P on csg-object, seeds 0,1,2:
  #   chamfer mean 0.022349, std 0.00123, σ used 0.00123 -> max 0.02605
  #   acc mean 0.010241, std 0.0005819, σ used 0.000582 -> max 0.01199
  #   comp mean 0.034457, std 0.001908, σ used 0.00191 -> max 0.04019
  #   f1 mean 0.7638, std 0.01906, σ used 0.0191 -> min 0.7066
  #   normal_consistency mean 0.88652, std 0.0005151, σ used 0.0177 (floored) -> min 0.8333
  #   psnr mean 23.828, std 0.2667, σ used 0.477 (floored) -> min 22.39
  #   ssim mean 0.88853, std 0.003939, σ used 0.0178 (floored) -> min 0.8352
  - variant: "AG+P"
    scene: "csg-object"
    chamfer: {max: 0.02605}
    acc: {max: 0.01199}
    comp: {max: 0.04019}
    f1: {min: 0.7066}
    normal_consistency: {min: 0.8333}
    psnr: {min: 22.39}
    ssim: {min: 0.8352}
  # AG on csg-object, seeds 0,1,2:
  #   chamfer mean 0.023313, std 0.001694, σ used 0.00169 -> max 0.0284
  #   acc mean 0.010339, std 0.000297, σ used 0.000297 -> max 0.01123
  #   comp mean 0.036287, std 0.003328, σ used 0.00333 -> max 0.04628
  #   f1 mean 0.7433, std 0.01327, σ used 0.0149 (floored) -> min 0.6987
  #   normal_consistency mean 0.88653, std 0.001495, σ used 0.0177 (floored) -> min 0.8333
  #   psnr mean 23.726, std 0.3006, σ used 0.475 (floored) -> min 22.3
  #   ssim mean 0.88642, std 0.004897, σ used 0.0177 (floored) -> min 0.8332
  - variant: "AG"
    scene: "csg-object"
    chamfer: {max: 0.0284}
    acc: {max: 0.01123}
    comp: {max: 0.04628}
    f1: {min: 0.6987}
    normal_consistency: {min: 0.8333}
    psnr: {min: 22.3}
    ssim: {min: 0.8332}
  # NG+P-curv on csg-object, seeds 0,1,2:
  #   chamfer mean 0.022272, std 0.002025, σ used 0.00202 -> max 0.02835
  #   acc mean 0.010154, std 0.000512, σ used 0.000512 -> max 0.0117
  #   comp mean 0.03439, std 0.004544, σ used 0.00454 -> max 0.04803
  #   f1 mean 0.76681, std 0.007625, σ used 0.0153 (floored) -> min 0.7208
  #   normal_consistency mean 0.88903, std 0.002004, σ used 0.0178 (floored) -> min 0.8356
  #   psnr mean 24.183, std 0.2688, σ used 0.484 (floored) -> min 22.73
  #   ssim mean 0.89478, std 0.001956, σ used 0.0179 (floored) -> min 0.841
  - variant: "NG+P-curv"
    scene: "csg-object"
    chamfer: {max: 0.02835}
    acc: {max: 0.0117}
    comp: {max: 0.04803}
    f1: {min: 0.7208}
    normal_consistency: {min: 0.8356}
    psnr: {min: 22.73}
    ssim: {min: 0.841}
  # NG+P-warmup on csg-object, seeds 0,1,2:
  #   chamfer mean 0.031688, std 0.001187, σ used 0.00119 -> max 0.03525
  #   acc mean 0.010585, std 0.0003786, σ used 0.000379 -> max 0.01173
  #   comp mean 0.052792, std 0.002002, σ used 0.002 -> max 0.0588
  #   f1 mean 0.72735, std 0.01902, σ used 0.019 -> min 0.6702
  #   normal_consistency mean 0.86543, std 0.004037, σ used 0.0173 (floored) -> min 0.8135
  #   psnr mean 22.994, std 0.1125, σ used 0.46 (floored) -> min 21.61
  #   ssim mean 0.87686, std 0.002966, σ used 0.0175 (floored) -> min 0.8242
  - variant: "NG+P-warmup"
    scene: "csg-object"
    chamfer: {max: 0.03525}
    acc: {max: 0.01173}
    comp: {max: 0.0588}
    f1: {min: 0.6702}
    normal_consistency: {min: 0.8135}
    psnr: {min: 21.61}
    ssim: {min: 0.8242}
  # MS on csg-object, seeds 0,1,2:
  #   chamfer mean 0.015604, std 0.001429, σ used 0.00143 -> max 0.0199
  #   acc mean 0.0089703, std 0.0003736, σ used 0.000374 -> max 0.0101
  #   comp mean 0.022238, std 0.002498, σ used 0.0025 -> max 0.02974
  #   f1 mean 0.73945, std 0.01037, σ used 0.0148 (floored) -> min 0.695
  #   normal_consistency mean 0.91118, std 0.004141, σ used 0.0182 (floored) -> min 0.8565
  #   psnr mean 23.435, std 0.2945, σ used 0.469 (floored) -> min 22.02
  #   ssim mean 0.87823, std 0.004171, σ used 0.0176 (floored) -> min 0.8255
  - variant: "MS"
    scene: "csg-object"
    chamfer: {max: 0.0199}
    acc: {max: 0.0101}
    comp: {max: 0.02974}
    f1: {min: 0.695}
    normal_consistency: {min: 0.8565}
    psnr: {min: 22.02}
    ssim: {min: 0.8255}
  # MS-frozen on csg-object, seeds 0,1,2:
  #   chamfer mean 0.015309, std 0.0005051, σ used 0.000505 -> max 0.01683
  #   acc mean 0.009411, std 0.0003628, σ used 0.000363 -> max 0.0105
  #   comp mean 0.021208, std 0.0006535, σ used 0.000654 -> max 0.02317
  #   f1 mean 0.72137, std 0.014, σ used 0.0144 (floored) -> min 0.678
  #   normal_consistency mean 0.91226, std 0.0009856, σ used 0.0182 (floored) -> min 0.8575
  #   psnr mean 23.368, std 0.217, σ used 0.467 (floored) -> min 21.96
  #   ssim mean 0.86952, std 0.002158, σ used 0.0174 (floored) -> min 0.8173
  - variant: "MS-frozen"
    scene: "csg-object"
    chamfer: {max: 0.01683}
    acc: {max: 0.0105}
    comp: {max: 0.02317}
    f1: {min: 0.678}
    normal_consistency: {min: 0.8575}
    psnr: {min: 21.96}
    ssim: {min: 0.8173}
  # MS-nocc on csg-object, seeds 0,1,2:
  #   chamfer mean 0.016171, std 0.002508, σ used 0.00251 -> max 0.0237
  #   acc mean 0.0096943, std 0.001396, σ used 0.0014 -> max 0.01389
  #   comp mean 0.022648, std 0.003648, σ used 0.00365 -> max 0.0336
  #   f1 mean 0.74476, std 0.02159, σ used 0.0216 -> min 0.6799
  #   normal_consistency mean 0.90791, std 0.01546, σ used 0.0182 (floored) -> min 0.8534
  #   psnr mean 24.831, std 0.6448, σ used 0.645 -> min 22.89
  #   ssim mean 0.89795, std 0.008967, σ used 0.018 (floored) -> min 0.844
  - variant: "MS-nocc"
    scene: "csg-object"
    chamfer: {max: 0.0237}
    acc: {max: 0.01389}
    comp: {max: 0.0336}
    f1: {min: 0.6799}
    normal_consistency: {min: 0.8534}
    psnr: {min: 22.89}
    ssim: {min: 0.844}
  # NG+P on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.069032, std 0.005602, σ used 0.0056 -> max 0.08584
  #   acc mean 0.029465, std 0.01436, σ used 0.0144 -> max 0.07254
  #   comp mean 0.1086, std 0.02312, σ used 0.0231 -> max 0.178
  #   f1 mean 0.61319, std 0.09543, σ used 0.0954 -> min 0.3268
  #   normal_consistency mean 0.83603, std 0.04009, σ used 0.0401 -> min 0.7157
  #   psnr mean 18.071, std 0.1783, σ used 0.361 (floored) -> min 16.98
  #   ssim mean 0.66437, std 0.01117, σ used 0.0133 (floored) -> min 0.6245
  - variant: "NG+P"
    scene: "thin-rods"
    chamfer: {max: 0.08584}
    acc: {max: 0.07254}
    comp: {max: 0.178}
    f1: {min: 0.3268}
    normal_consistency: {min: 0.7157}
    psnr: {min: 16.98}
    ssim: {min: 0.6245}
  # NG on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.073369, std 0.006892, σ used 0.00689 -> max 0.09405
  #   acc mean 0.032769, std 0.01436, σ used 0.0144 -> max 0.07586
  #   comp mean 0.11397, std 0.02559, σ used 0.0256 -> max 0.1908
  #   f1 mean 0.54694, std 0.0227, σ used 0.0227 -> min 0.4788
  #   normal_consistency mean 0.83153, std 0.04467, σ used 0.0447 -> min 0.6975
  #   psnr mean 17.972, std 0.2795, σ used 0.359 (floored) -> min 16.89
  #   ssim mean 0.65691, std 0.01531, σ used 0.0153 -> min 0.6109
  - variant: "NG"
    scene: "thin-rods"
    chamfer: {max: 0.09405}
    acc: {max: 0.07586}
    comp: {max: 0.1908}
    f1: {min: 0.4788}
    normal_consistency: {min: 0.6975}
    psnr: {min: 16.89}
    ssim: {min: 0.6109}
  # AG+P on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.06061, std 0.005362, σ used 0.00536 -> max 0.0767
  #   acc mean 0.034494, std 0.01137, σ used 0.0114 -> max 0.0686
  #   comp mean 0.086725, std 0.005231, σ used 0.00523 -> max 0.1025
  #   f1 mean 0.51718, std 0.03021, σ used 0.0302 -> min 0.4265
  #   normal_consistency mean 0.81845, std 0.02167, σ used 0.0217 -> min 0.7534
  #   psnr mean 18.271, std 0.3174, σ used 0.365 (floored) -> min 17.17
  #   ssim mean 0.67258, std 0.01536, σ used 0.0154 -> min 0.6264
  - variant: "AG+P"
    scene: "thin-rods"
    chamfer: {max: 0.0767}
    acc: {max: 0.0686}
    comp: {max: 0.1025}
    f1: {min: 0.4265}
    normal_consistency: {min: 0.7534}
    psnr: {min: 17.17}
    ssim: {min: 0.6264}
  # AG on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.058837, std 0.003505, σ used 0.00351 -> max 0.06936
  #   acc mean 0.031326, std 0.01479, σ used 0.0148 -> max 0.07569
  #   comp mean 0.086347, std 0.007793, σ used 0.00779 -> max 0.1098
  #   f1 mean 0.51272, std 0.04284, σ used 0.0428 -> min 0.3841
  #   normal_consistency mean 0.82305, std 0.0246, σ used 0.0246 -> min 0.7492
  #   psnr mean 18.365, std 0.317, σ used 0.367 (floored) -> min 17.26
  #   ssim mean 0.67711, std 0.0158, σ used 0.0158 -> min 0.6297
  - variant: "AG"
    scene: "thin-rods"
    chamfer: {max: 0.06936}
    acc: {max: 0.07569}
    comp: {max: 0.1098}
    f1: {min: 0.3841}
    normal_consistency: {min: 0.7492}
    psnr: {min: 17.26}
    ssim: {min: 0.6297}
  # NG+P-curv on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.06047, std 0.001076, σ used 0.00121 (floored) -> max 0.0641
  #   acc mean 0.030638, std 0.01253, σ used 0.0125 -> max 0.06823
  #   comp mean 0.090303, std 0.01405, σ used 0.014 -> max 0.1325
  #   f1 mean 0.57836, std 0.08151, σ used 0.0815 -> min 0.3338
  #   normal_consistency mean 0.83251, std 0.0367, σ used 0.0367 -> min 0.7224
  #   psnr mean 18.398, std 0.1204, σ used 0.368 (floored) -> min 17.29
  #   ssim mean 0.67957, std 0.007026, σ used 0.0136 (floored) -> min 0.6387
  - variant: "NG+P-curv"
    scene: "thin-rods"
    chamfer: {max: 0.0641}
    acc: {max: 0.06823}
    comp: {max: 0.1325}
    f1: {min: 0.3338}
    normal_consistency: {min: 0.7224}
    psnr: {min: 17.29}
    ssim: {min: 0.6387}
  # NG+P-warmup on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.081682, std 0.02395, σ used 0.024 -> max 0.1536
  #   acc mean 0.028383, std 0.01844, σ used 0.0184 -> max 0.08371
  #   comp mean 0.13498, std 0.06635, σ used 0.0663 -> max 0.3341
  #   f1 mean 0.62038, std 0.04881, σ used 0.0488 -> min 0.4739
  #   normal_consistency mean 0.83538, std 0.04511, σ used 0.0451 -> min 0.7
  #   psnr mean 17.872, std 0.07091, σ used 0.357 (floored) -> min 16.79
  #   ssim mean 0.65701, std 0.01035, σ used 0.0131 (floored) -> min 0.6175
  - variant: "NG+P-warmup"
    scene: "thin-rods"
    chamfer: {max: 0.1536}
    acc: {max: 0.08371}
    comp: {max: 0.3341}
    f1: {min: 0.4739}
    normal_consistency: {min: 0.7}
    psnr: {min: 16.79}
    ssim: {min: 0.6175}
  # MS on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.083542, std 0.02412, σ used 0.0241 -> max 0.156
  #   acc mean 0.020924, std 0.002586, σ used 0.00259 -> max 0.02869
  #   comp mean 0.14616, std 0.04566, σ used 0.0457 -> max 0.2832
  #   f1 mean 0.4543, std 0.05599, σ used 0.056 -> min 0.2863
  #   normal_consistency mean 0.90442, std 0.01516, σ used 0.0181 (floored) -> min 0.8501
  #   psnr mean 18.195, std 0.5669, σ used 0.567 -> min 16.49
  #   ssim mean 0.66601, std 0.02662, σ used 0.0266 -> min 0.5861
  - variant: "MS"
    scene: "thin-rods"
    chamfer: {max: 0.156}
    acc: {max: 0.02869}
    comp: {max: 0.2832}
    f1: {min: 0.2863}
    normal_consistency: {min: 0.8501}
    psnr: {min: 16.49}
    ssim: {min: 0.5861}
  # MS-frozen on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.090177, std 0.009821, σ used 0.00982 -> max 0.1197
  #   acc mean 0.02377, std 0.002199, σ used 0.0022 -> max 0.03037
  #   comp mean 0.15658, std 0.01767, σ used 0.0177 -> max 0.2096
  #   f1 mean 0.46854, std 0.04273, σ used 0.0427 -> min 0.3403
  #   normal_consistency mean 0.89793, std 0.009349, σ used 0.018 (floored) -> min 0.844
  #   psnr mean 18.041, std 0.4247, σ used 0.425 -> min 16.76
  #   ssim mean 0.65433, std 0.02117, σ used 0.0212 -> min 0.5908
  - variant: "MS-frozen"
    scene: "thin-rods"
    chamfer: {max: 0.1197}
    acc: {max: 0.03037}
    comp: {max: 0.2096}
    f1: {min: 0.3403}
    normal_consistency: {min: 0.844}
    psnr: {min: 16.76}
    ssim: {min: 0.5908}
  # MS-nocc on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.030706, std 0.002586, σ used 0.00259 -> max 0.03847
  #   acc mean 0.025105, std 0.007185, σ used 0.00718 -> max 0.04666
  #   comp mean 0.036307, std 0.002038, σ used 0.00204 -> max 0.04242
  #   f1 mean 0.55646, std 0.04259, σ used 0.0426 -> min 0.4287
  #   normal_consistency mean 0.90769, std 0.0324, σ used 0.0324 -> min 0.8104
  #   psnr mean 20.41, std 0.3044, σ used 0.408 (floored) -> min 19.18
  #   ssim mean 0.75, std 0.0111, σ used 0.015 (floored) -> min 0.7049
  - variant: "MS-nocc"
    scene: "thin-rods"
    chamfer: {max: 0.03847}
    acc: {max: 0.04666}
    comp: {max: 0.04242}
    f1: {min: 0.4287}
    normal_consistency: {min: 0.8104}
    psnr: {min: 19.18}
    ssim: {min: 0.7049}
  # NG+P on bowl, seeds 0,1,2:
  #   chamfer mean 0.053323, std 0.000235, σ used 0.00107 (floored) -> max 0.05653
  #   acc mean 0.0599, std 0.0002001, σ used 0.0012 (floored) -> max 0.0635
  #   comp mean 0.046747, std 0.0005859, σ used 0.000935 (floored) -> max 0.04956
  #   f1 mean 0.63019, std 0.0007504, σ used 0.0126 (floored) -> min 0.5923
  #   normal_consistency mean 0.87756, std 0.003054, σ used 0.0176 (floored) -> min 0.8249
  #   psnr mean 25.032, std 0.1296, σ used 0.501 (floored) -> min 23.53
  #   ssim mean 0.86149, std 0.001632, σ used 0.0172 (floored) -> min 0.8098
  - variant: "NG+P"
    scene: "bowl"
    chamfer: {max: 0.05653}
    acc: {max: 0.0635}
    comp: {max: 0.04956}
    f1: {min: 0.5923}
    normal_consistency: {min: 0.8249}
    psnr: {min: 23.53}
    ssim: {min: 0.8098}
  # NG on bowl, seeds 0,1,2:
  #   chamfer mean 0.053366, std 0.0001454, σ used 0.00107 (floored) -> max 0.05657
  #   acc mean 0.059657, std 0.0001174, σ used 0.00119 (floored) -> max 0.06324
  #   comp mean 0.047076, std 0.0003902, σ used 0.000942 (floored) -> max 0.04991
  #   f1 mean 0.62925, std 0.001923, σ used 0.0126 (floored) -> min 0.5914
  #   normal_consistency mean 0.88054, std 0.002639, σ used 0.0176 (floored) -> min 0.8277
  #   psnr mean 25.116, std 0.08321, σ used 0.502 (floored) -> min 23.6
  #   ssim mean 0.86136, std 0.0004703, σ used 0.0172 (floored) -> min 0.8096
  - variant: "NG"
    scene: "bowl"
    chamfer: {max: 0.05657}
    acc: {max: 0.06324}
    comp: {max: 0.04991}
    f1: {min: 0.5914}
    normal_consistency: {min: 0.8277}
    psnr: {min: 23.6}
    ssim: {min: 0.8096}
  # AG+P on bowl, seeds 0,1,2:
  #   chamfer mean 0.054161, std 0.0004289, σ used 0.00108 (floored) -> max 0.05742
  #   acc mean 0.061818, std 0.001241, σ used 0.00124 -> max 0.06555
  #   comp mean 0.046503, std 0.0004149, σ used 0.00093 (floored) -> max 0.0493
  #   f1 mean 0.62811, std 0.001266, σ used 0.0126 (floored) -> min 0.5904
  #   normal_consistency mean 0.87801, std 0.001194, σ used 0.0176 (floored) -> min 0.8253
  #   psnr mean 24.884, std 0.09958, σ used 0.498 (floored) -> min 23.39
  #   ssim mean 0.86015, std 0.001963, σ used 0.0172 (floored) -> min 0.8085
  - variant: "AG+P"
    scene: "bowl"
    chamfer: {max: 0.05742}
    acc: {max: 0.06555}
    comp: {max: 0.0493}
    f1: {min: 0.5904}
    normal_consistency: {min: 0.8253}
    psnr: {min: 23.39}
    ssim: {min: 0.8085}
  # AG on bowl, seeds 0,1,2:
  #   chamfer mean 0.054335, std 0.0001751, σ used 0.00109 (floored) -> max 0.0576
  #   acc mean 0.062655, std 0.000496, σ used 0.00125 (floored) -> max 0.06642
  #   comp mean 0.046016, std 0.0002756, σ used 0.00092 (floored) -> max 0.04878
  #   f1 mean 0.62754, std 0.001396, σ used 0.0126 (floored) -> min 0.5898
  #   normal_consistency mean 0.87849, std 0.0004527, σ used 0.0176 (floored) -> min 0.8257
  #   psnr mean 24.878, std 0.1533, σ used 0.498 (floored) -> min 23.38
  #   ssim mean 0.85924, std 0.001894, σ used 0.0172 (floored) -> min 0.8076
  - variant: "AG"
    scene: "bowl"
    chamfer: {max: 0.0576}
    acc: {max: 0.06642}
    comp: {max: 0.04878}
    f1: {min: 0.5898}
    normal_consistency: {min: 0.8257}
    psnr: {min: 23.38}
    ssim: {min: 0.8076}
  # NG+P-curv on bowl, seeds 0,1,2:
  #   chamfer mean 0.054441, std 0.000533, σ used 0.00109 (floored) -> max 0.05771
  #   acc mean 0.062494, std 0.001149, σ used 0.00125 (floored) -> max 0.06625
  #   comp mean 0.046388, std 0.0002083, σ used 0.000928 (floored) -> max 0.04918
  #   f1 mean 0.62703, std 0.001693, σ used 0.0125 (floored) -> min 0.5894
  #   normal_consistency mean 0.87987, std 0.0005677, σ used 0.0176 (floored) -> min 0.827
  #   psnr mean 24.991, std 0.01382, σ used 0.5 (floored) -> min 23.49
  #   ssim mean 0.86242, std 0.0004001, σ used 0.0172 (floored) -> min 0.8106
  - variant: "NG+P-curv"
    scene: "bowl"
    chamfer: {max: 0.05771}
    acc: {max: 0.06625}
    comp: {max: 0.04918}
    f1: {min: 0.5894}
    normal_consistency: {min: 0.827}
    psnr: {min: 23.49}
    ssim: {min: 0.8106}
  # NG+P-warmup on bowl, seeds 0,1,2:
  #   chamfer mean 0.053231, std 0.0002962, σ used 0.00106 (floored) -> max 0.05643
  #   acc mean 0.059593, std 0.0003701, σ used 0.00119 (floored) -> max 0.06317
  #   comp mean 0.046869, std 0.0004665, σ used 0.000937 (floored) -> max 0.04969
  #   f1 mean 0.6304, std 0.00106, σ used 0.0126 (floored) -> min 0.5925
  #   normal_consistency mean 0.8799, std 0.002846, σ used 0.0176 (floored) -> min 0.8271
  #   psnr mean 25.164, std 0.1215, σ used 0.503 (floored) -> min 23.65
  #   ssim mean 0.86287, std 0.002249, σ used 0.0173 (floored) -> min 0.811
  - variant: "NG+P-warmup"
    scene: "bowl"
    chamfer: {max: 0.05643}
    acc: {max: 0.06317}
    comp: {max: 0.04969}
    f1: {min: 0.5925}
    normal_consistency: {min: 0.8271}
    psnr: {min: 23.65}
    ssim: {min: 0.811}
  # MS on bowl, seeds 0,1,2:
  #   chamfer mean 0.028576, std 0.01672, σ used 0.0167 -> max 0.07875
  #   acc mean 0.031783, std 0.02086, σ used 0.0209 -> max 0.09437
  #   comp mean 0.025369, std 0.01262, σ used 0.0126 -> max 0.06323
  #   f1 mean 0.61927, std 0.03349, σ used 0.0335 -> min 0.5187
  #   normal_consistency mean 0.91646, std 0.02122, σ used 0.0212 -> min 0.8527
  #   psnr mean 24.113, std 0.5392, σ used 0.539 -> min 22.49
  #   ssim mean 0.87255, std 0.01305, σ used 0.0175 (floored) -> min 0.8201
  - variant: "MS"
    scene: "bowl"
    chamfer: {max: 0.07875}
    acc: {max: 0.09437}
    comp: {max: 0.06323}
    f1: {min: 0.5187}
    normal_consistency: {min: 0.8527}
    psnr: {min: 22.49}
    ssim: {min: 0.8201}
  # MS-frozen on bowl, seeds 0,1,2:
  #   chamfer mean 0.03144, std 0.01677, σ used 0.0168 -> max 0.08175
  #   acc mean 0.037014, std 0.02013, σ used 0.0201 -> max 0.09741
  #   comp mean 0.025865, std 0.01344, σ used 0.0134 -> max 0.06619
  #   f1 mean 0.67156, std 0.03839, σ used 0.0384 -> min 0.5563
  #   normal_consistency mean 0.91139, std 0.01811, σ used 0.0182 (floored) -> min 0.8567
  #   psnr mean 23.667, std 0.4238, σ used 0.473 (floored) -> min 22.24
  #   ssim mean 0.86965, std 0.01434, σ used 0.0174 (floored) -> min 0.8174
  - variant: "MS-frozen"
    scene: "bowl"
    chamfer: {max: 0.08175}
    acc: {max: 0.09741}
    comp: {max: 0.06619}
    f1: {min: 0.5563}
    normal_consistency: {min: 0.8567}
    psnr: {min: 22.24}
    ssim: {min: 0.8174}
  # MS-nocc on bowl, seeds 0,1,2:
  #   chamfer mean 0.037846, std 0.01532, σ used 0.0153 -> max 0.08382
  #   acc mean 0.042702, std 0.01898, σ used 0.019 -> max 0.09965
  #   comp mean 0.03299, std 0.01171, σ used 0.0117 -> max 0.06811
  #   f1 mean 0.61966, std 0.02029, σ used 0.0203 -> min 0.5587
  #   normal_consistency mean 0.91726, std 0.02332, σ used 0.0233 -> min 0.8473
  #   psnr mean 25.363, std 0.2455, σ used 0.507 (floored) -> min 23.84
  #   ssim mean 0.87867, std 0.01382, σ used 0.0176 (floored) -> min 0.8259
  - variant: "MS-nocc"
    scene: "bowl"
    chamfer: {max: 0.08382}
    acc: {max: 0.09965}
    comp: {max: 0.06811}
    f1: {min: 0.5587}
    normal_consistency: {min: 0.8473}
    psnr: {min: 23.84}
    ssim: {min: 0.8259}
  # NG+P on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.063432, std 0.002041, σ used 0.00204 -> max 0.06956
  #   acc mean 0.067276, std 0.002203, σ used 0.0022 -> max 0.07389
  #   comp mean 0.059588, std 0.002144, σ used 0.00214 -> max 0.06603
  #   f1 mean 0.1744, std 0.01657, σ used 0.0166 -> min 0.1246
  #   normal_consistency mean 0.88703, std 0.009305, σ used 0.0177 (floored) -> min 0.8338
  #   psnr mean 30.286, std 0.9412, σ used 0.941 -> min 27.46
  #   ssim mean 0.93563, std 0.009434, σ used 0.0187 (floored) -> min 0.8794
  - variant: "NG+P"
    scene: "textureless-planes"
    chamfer: {max: 0.06956}
    acc: {max: 0.07389}
    comp: {max: 0.06603}
    f1: {min: 0.1246}
    normal_consistency: {min: 0.8338}
    psnr: {min: 27.46}
    ssim: {min: 0.8794}
  # NG on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.064699, std 0.003316, σ used 0.00332 -> max 0.07465
  #   acc mean 0.068042, std 0.003549, σ used 0.00355 -> max 0.07869
  #   comp mean 0.061355, std 0.00316, σ used 0.00316 -> max 0.07084
  #   f1 mean 0.1793, std 0.02882, σ used 0.0288 -> min 0.09284
  #   normal_consistency mean 0.88778, std 0.004727, σ used 0.0178 (floored) -> min 0.8345
  #   psnr mean 30.106, std 0.478, σ used 0.602 (floored) -> min 28.29
  #   ssim mean 0.93535, std 0.005769, σ used 0.0187 (floored) -> min 0.8792
  - variant: "NG"
    scene: "textureless-planes"
    chamfer: {max: 0.07465}
    acc: {max: 0.07869}
    comp: {max: 0.07084}
    f1: {min: 0.09284}
    normal_consistency: {min: 0.8345}
    psnr: {min: 28.29}
    ssim: {min: 0.8792}
  # AG+P on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.0622, std 0.0006711, σ used 0.00124 (floored) -> max 0.06594
  #   acc mean 0.067389, std 0.001676, σ used 0.00168 -> max 0.07242
  #   comp mean 0.057011, std 0.0008804, σ used 0.00114 (floored) -> max 0.06044
  #   f1 mean 0.18415, std 0.01186, σ used 0.0119 -> min 0.1485
  #   normal_consistency mean 0.85753, std 0.01716, σ used 0.0172 -> min 0.806
  #   psnr mean 30.51, std 0.595, σ used 0.61 (floored) -> min 28.67
  #   ssim mean 0.93767, std 0.006889, σ used 0.0188 (floored) -> min 0.8814
  - variant: "AG+P"
    scene: "textureless-planes"
    chamfer: {max: 0.06594}
    acc: {max: 0.07242}
    comp: {max: 0.06044}
    f1: {min: 0.1485}
    normal_consistency: {min: 0.806}
    psnr: {min: 28.67}
    ssim: {min: 0.8814}
  # AG on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.062296, std 0.001431, σ used 0.00143 -> max 0.06659
  #   acc mean 0.067916, std 0.002953, σ used 0.00295 -> max 0.07678
  #   comp mean 0.056675, std 0.001794, σ used 0.00179 -> max 0.06206
  #   f1 mean 0.18841, std 0.01751, σ used 0.0175 -> min 0.1358
  #   normal_consistency mean 0.85499, std 0.02812, σ used 0.0281 -> min 0.7706
  #   psnr mean 30.454, std 0.9397, σ used 0.94 -> min 27.63
  #   ssim mean 0.93686, std 0.00823, σ used 0.0187 (floored) -> min 0.8806
  - variant: "AG"
    scene: "textureless-planes"
    chamfer: {max: 0.06659}
    acc: {max: 0.07678}
    comp: {max: 0.06206}
    f1: {min: 0.1358}
    normal_consistency: {min: 0.7706}
    psnr: {min: 27.63}
    ssim: {min: 0.8806}
  # NG+P-curv on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.059775, std 0.002011, σ used 0.00201 -> max 0.06581
  #   acc mean 0.065389, std 0.001745, σ used 0.00175 -> max 0.07063
  #   comp mean 0.054161, std 0.003412, σ used 0.00341 -> max 0.0644
  #   f1 mean 0.20033, std 0.03436, σ used 0.0344 -> min 0.09725
  #   normal_consistency mean 0.85552, std 0.01914, σ used 0.0191 -> min 0.7981
  #   psnr mean 30.522, std 0.7301, σ used 0.73 -> min 28.33
  #   ssim mean 0.93855, std 0.007291, σ used 0.0188 (floored) -> min 0.8822
  - variant: "NG+P-curv"
    scene: "textureless-planes"
    chamfer: {max: 0.06581}
    acc: {max: 0.07063}
    comp: {max: 0.0644}
    f1: {min: 0.09725}
    normal_consistency: {min: 0.7981}
    psnr: {min: 28.33}
    ssim: {min: 0.8822}
  # NG+P-warmup on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.063631, std 0.005905, σ used 0.00591 -> max 0.08135
  #   acc mean 0.065675, std 0.005909, σ used 0.00591 -> max 0.08341
  #   comp mean 0.061587, std 0.005918, σ used 0.00592 -> max 0.07935
  #   f1 mean 0.1432, std 0.01913, σ used 0.0191 -> min 0.08579
  #   normal_consistency mean 0.89058, std 0.01177, σ used 0.0178 (floored) -> min 0.8371
  #   psnr mean 30.342, std 0.7393, σ used 0.739 -> min 28.12
  #   ssim mean 0.93751, std 0.008068, σ used 0.0188 (floored) -> min 0.8812
  - variant: "NG+P-warmup"
    scene: "textureless-planes"
    chamfer: {max: 0.08135}
    acc: {max: 0.08341}
    comp: {max: 0.07935}
    f1: {min: 0.08579}
    normal_consistency: {min: 0.8371}
    psnr: {min: 28.12}
    ssim: {min: 0.8812}
  # MS on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.21908, std 0.002193, σ used 0.00438 (floored) -> max 0.2323
  #   acc mean 0.073452, std 0.007196, σ used 0.0072 -> max 0.09505
  #   comp mean 0.36472, std 0.006015, σ used 0.00729 (floored) -> max 0.3867
  #   f1 mean 0.052293, std 0.007494, σ used 0.00749 -> min 0.02981
  #   normal_consistency mean 0.70129, std 0.02047, σ used 0.0205 -> min 0.6398
  #   psnr mean 19.778, std 0.2214, σ used 0.396 (floored) -> min 18.59
  #   ssim mean 0.73929, std 0.01182, σ used 0.0148 (floored) -> min 0.6949
  - variant: "MS"
    scene: "textureless-planes"
    chamfer: {max: 0.2323}
    acc: {max: 0.09505}
    comp: {max: 0.3867}
    f1: {min: 0.02981}
    normal_consistency: {min: 0.6398}
    psnr: {min: 18.59}
    ssim: {min: 0.6949}
  # MS-frozen on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.21099, std 0.008525, σ used 0.00853 -> max 0.2366
  #   acc mean 0.06583, std 0.004005, σ used 0.004 -> max 0.07785
  #   comp mean 0.35614, std 0.01806, σ used 0.0181 -> max 0.4104
  #   f1 mean 0.073078, std 0.001485, σ used 0.00149 -> min 0.06862
  #   normal_consistency mean 0.68586, std 0.0133, σ used 0.0137 (floored) -> min 0.6447
  #   psnr mean 19.794, std 0.3096, σ used 0.396 (floored) -> min 18.6
  #   ssim mean 0.74093, std 0.01254, σ used 0.0148 (floored) -> min 0.6964
  - variant: "MS-frozen"
    scene: "textureless-planes"
    chamfer: {max: 0.2366}
    acc: {max: 0.07785}
    comp: {max: 0.4104}
    f1: {min: 0.06862}
    normal_consistency: {min: 0.6447}
    psnr: {min: 18.6}
    ssim: {min: 0.6964}
  # MS-nocc on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.15911, std 0.03169, σ used 0.0317 -> max 0.2542
  #   acc mean 0.081028, std 0.01664, σ used 0.0166 -> max 0.131
  #   comp mean 0.23719, std 0.07389, σ used 0.0739 -> max 0.4589
  #   f1 mean 0.090464, std 0.005208, σ used 0.00521 -> min 0.07483
  #   normal_consistency mean 0.66593, std 0.01737, σ used 0.0174 -> min 0.6138
  #   psnr mean 20.93, std 0.2359, σ used 0.419 (floored) -> min 19.67
  #   ssim mean 0.77681, std 0.02417, σ used 0.0242 -> min 0.7043
  - variant: "MS-nocc"
    scene: "textureless-planes"
    chamfer: {max: 0.2542}
    acc: {max: 0.131}
    comp: {max: 0.4589}
    f1: {min: 0.07483}
    normal_consistency: {min: 0.6138}
    psnr: {min: 19.67}
    ssim: {min: 0.7043}
  # The classical baselines (tsdf-light, poisson-light), proposed the same way on 2026-12-22
  # from their 24 runs on the compiled MVS prior (the kernel's revision 3), which replaced
  # the runs on the torch cost that morning; reviewed: the baselines are deterministic but for
  # Poisson's last digits, so their σ is the floor. Against the torch-cost runs the figures
  # moved by up to 7 % (poisson-light acc on bowl, 0.01551 -> 0.01666): a prior grown at
  # another float rounding keeps a few other pixels, and Poisson's surface follows them.
  # tsdf-light on csg-object, seeds 0,1,2:
  #   chamfer mean 0.020632, std 0, σ used 0.000413 (floored) -> max 0.02187
  #   acc mean 0.020073, std 0, σ used 0.000401 (floored) -> max 0.02128
  #   comp mean 0.021191, std 0, σ used 0.000424 (floored) -> max 0.02247
  #   f1 mean 0.43043, std 6.799e-17, σ used 0.00861 (floored) -> min 0.4046
  #   normal_consistency mean 0.70219, std 0, σ used 0.014 (floored) -> min 0.66
  #   psnr: no bar, missing in a run
  #   ssim: no bar, missing in a run
  - variant: "tsdf-light"
    scene: "csg-object"
    chamfer: {max: 0.02187}
    acc: {max: 0.02128}
    comp: {max: 0.02247}
    f1: {min: 0.4046}
    normal_consistency: {min: 0.66}
  # poisson-light on csg-object, seeds 0,1,2:
  #   chamfer mean 0.021772, std 1.013e-05, σ used 0.000435 (floored) -> max 0.02308
  #   acc mean 0.024598, std 1.439e-05, σ used 0.000492 (floored) -> max 0.02608
  #   comp mean 0.018946, std 5.927e-06, σ used 0.000379 (floored) -> max 0.02009
  #   f1 mean 0.55357, std 0.0001997, σ used 0.0111 (floored) -> min 0.5203
  #   normal_consistency mean 0.72309, std 0.000312, σ used 0.0145 (floored) -> min 0.6797
  #   psnr: no bar, missing in a run
  #   ssim: no bar, missing in a run
  - variant: "poisson-light"
    scene: "csg-object"
    chamfer: {max: 0.02308}
    acc: {max: 0.02608}
    comp: {max: 0.02009}
    f1: {min: 0.5203}
    normal_consistency: {min: 0.6797}
  # tsdf-light on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.036145, std 0, σ used 0.000723 (floored) -> max 0.03832
  #   acc mean 0.01989, std 0, σ used 0.000398 (floored) -> max 0.02109
  #   comp mean 0.052401, std 0, σ used 0.00105 (floored) -> max 0.05555
  #   f1 mean 0.41205, std 6.799e-17, σ used 0.00824 (floored) -> min 0.3873
  #   normal_consistency mean 0.70968, std 1.36e-16, σ used 0.0142 (floored) -> min 0.6671
  #   psnr: no bar, missing in a run
  #   ssim: no bar, missing in a run
  - variant: "tsdf-light"
    scene: "thin-rods"
    chamfer: {max: 0.03832}
    acc: {max: 0.02109}
    comp: {max: 0.05555}
    f1: {min: 0.3873}
    normal_consistency: {min: 0.6671}
  # poisson-light on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.032791, std 2.334e-05, σ used 0.000656 (floored) -> max 0.03476
  #   acc mean 0.038466, std 3.89e-05, σ used 0.000769 (floored) -> max 0.04078
  #   comp mean 0.027115, std 9.881e-06, σ used 0.000542 (floored) -> max 0.02875
  #   f1 mean 0.38117, std 0.000484, σ used 0.00762 (floored) -> min 0.3583
  #   normal_consistency mean 0.61137, std 0.0003163, σ used 0.0122 (floored) -> min 0.5746
  #   psnr: no bar, missing in a run
  #   ssim: no bar, missing in a run
  - variant: "poisson-light"
    scene: "thin-rods"
    chamfer: {max: 0.03476}
    acc: {max: 0.04078}
    comp: {max: 0.02875}
    f1: {min: 0.3583}
    normal_consistency: {min: 0.5746}
  # tsdf-light on bowl, seeds 0,1,2:
  #   chamfer mean 0.016916, std 0, σ used 0.000338 (floored) -> max 0.01794
  #   acc mean 0.018835, std 0, σ used 0.000377 (floored) -> max 0.01997
  #   comp mean 0.014997, std 2.125e-18, σ used 0.0003 (floored) -> max 0.0159
  #   f1 mean 0.41167, std 0, σ used 0.00823 (floored) -> min 0.3869
  #   normal_consistency mean 0.69634, std 0, σ used 0.0139 (floored) -> min 0.6545
  #   psnr: no bar, missing in a run
  #   ssim: no bar, missing in a run
  - variant: "tsdf-light"
    scene: "bowl"
    chamfer: {max: 0.01794}
    acc: {max: 0.01997}
    comp: {max: 0.0159}
    f1: {min: 0.3869}
    normal_consistency: {min: 0.6545}
  # poisson-light on bowl, seeds 0,1,2:
  #   chamfer mean 0.01294, std 7.127e-06, σ used 0.000259 (floored) -> max 0.01372
  #   acc mean 0.016659, std 1.503e-05, σ used 0.000333 (floored) -> max 0.01766
  #   comp mean 0.009222, std 1.918e-06, σ used 0.000184 (floored) -> max 0.009776
  #   f1 mean 0.75234, std 0.0003892, σ used 0.015 (floored) -> min 0.7071
  #   normal_consistency mean 0.84695, std 0.000334, σ used 0.0169 (floored) -> min 0.7961
  #   psnr: no bar, missing in a run
  #   ssim: no bar, missing in a run
  - variant: "poisson-light"
    scene: "bowl"
    chamfer: {max: 0.01372}
    acc: {max: 0.01766}
    comp: {max: 0.009776}
    f1: {min: 0.7071}
    normal_consistency: {min: 0.7961}
  # tsdf-light on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.044436, std 8.498e-18, σ used 0.000889 (floored) -> max 0.04711
  #   acc mean 0.02737, std 0, σ used 0.000547 (floored) -> max 0.02902
  #   comp mean 0.061503, std 0, σ used 0.00123 (floored) -> max 0.0652
  #   f1 mean 0.19023, std 0, σ used 0.0038 (floored) -> min 0.1788
  #   normal_consistency mean 0.55794, std 0, σ used 0.0112 (floored) -> min 0.5244
  #   psnr: no bar, missing in a run
  #   ssim: no bar, missing in a run
  - variant: "tsdf-light"
    scene: "textureless-planes"
    chamfer: {max: 0.04711}
    acc: {max: 0.02902}
    comp: {max: 0.0652}
    f1: {min: 0.1788}
    normal_consistency: {min: 0.5244}
  # poisson-light on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.066448, std 4.543e-05, σ used 0.00133 (floored) -> max 0.07044
  #   acc mean 0.03753, std 3.343e-05, σ used 0.000751 (floored) -> max 0.03979
  #   comp mean 0.095366, std 6.45e-05, σ used 0.00191 (floored) -> max 0.1011
  #   f1 mean 0.18851, std 9.069e-05, σ used 0.00377 (floored) -> min 0.1771
  #   normal_consistency mean 0.62428, std 0.0007008, σ used 0.0125 (floored) -> min 0.5868
  #   psnr: no bar, missing in a run
  #   ssim: no bar, missing in a run
  - variant: "poisson-light"
    scene: "textureless-planes"
    chamfer: {max: 0.07044}
    acc: {max: 0.03979}
    comp: {max: 0.1011}
    f1: {min: 0.1771}
    normal_consistency: {min: 0.5868}
ratios:
  # MegaSurf's headline on the scene built for it, set by hand by the same rule: per-seed
  # MS / NG+P chamfer on csg-object 0.5707, 0.4815, 0.5254 (seeds 0-2), mean 0.5259, std 0.0446
  # -> mean + 3σ = 0.6595, rounded out to 0.66. The mean of the seed means gives 0.5258.
  - {ratio: MS / NG+P, scene: csg-object, chamfer: {max: 0.66}}
