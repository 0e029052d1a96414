# PROVISIONAL bars for the paper matrix, proposed by `ablate --matrix paper --out DIR
# --report-only --propose-bars tests/thresholds/paper.yaml` on 2026-12-17 from a copy of the
# committed store reports/paper/results.sqlite (matrix paper, sha256 d55bdcd144455b6c; 72 ok runs
# of the current plan, made 2026-12-14 to 2026-12-15 by the git revisions 0d58f25, 18ae772,
# 5cf66db, 6f9dc60, 8e15b25, 9138b6f, b84b79d, dd7fa69, e7511b2, ebd7e9f, f0d8091, f136e1b; some
# of them dirty). They hold that store to itself, so that tests/test_ablations_check.py exercises
# `--check` on a real matrix; the lead replaces them with bars proposed from runs of the current
# recon defaults. MS, MS-frozen and MS-nocc have no bars: their 36 rows were made with the MVS
# prior's version 1, and the run ids of MegaSurf runs now hold the version (2 today), so they are
# not runs of the current plan.
# Rule: per (variant, scene, metric), over the seeds that ran ok, a bar sits 3 seed standard
# deviations beyond the mean in the metric's bad direction (max = mean + 3σ where lower is better,
# min = mean − 3σ where higher is better), rounded outward to 4 significant digits. σ is the
# sample std (ddof 1), floored at 2 % of |mean| (cost figures: 50 %) and at half a unit of the
# metric's last table digit, so that a zero spread or a single seed never puts a bar on a run's
# exact figure. A metric at its worst bound (F1 0, a distance at the clamp) gets no bar. Review
# before committing: a bar is a promise that the method does at least this well.
matrix: "paper"
aggregate: mean
provisional: true
bars:
  # NG+P on csg-object, seeds 0,1,2:
  #   chamfer mean 0.018489, std 0.0002521, σ used 0.00037 (floored) -> max 0.0196
  #   acc mean 0.010494, std 0.0004311, σ used 0.000431 -> max 0.01179
  #   comp mean 0.026483, std 0.0007737, σ used 0.000774 -> max 0.02881
  #   f1 mean 0.71357, std 0.007026, σ used 0.0143 (floored) -> min 0.6707
  #   normal_consistency mean 0.81881, std 0.007353, σ used 0.0164 (floored) -> min 0.7696
  #   psnr mean 22.654, std 0.09678, σ used 0.453 (floored) -> min 21.29
  #   ssim mean 0.86173, std 0.00113, σ used 0.0172 (floored) -> min 0.81
  - variant: "NG+P"
    scene: "csg-object"
    chamfer: {max: 0.0196}
    acc: {max: 0.01179}
    comp: {max: 0.02881}
    f1: {min: 0.6707}
    normal_consistency: {min: 0.7696}
    psnr: {min: 21.29}
    ssim: {min: 0.81}
  # NG on csg-object, seeds 0,1,2:
  #   chamfer mean 0.018809, std 0.0003869, σ used 0.000387 -> max 0.01997
  #   acc mean 0.010782, std 0.0003211, σ used 0.000321 -> max 0.01175
  #   comp mean 0.026835, std 0.0006967, σ used 0.000697 -> max 0.02893
  #   f1 mean 0.70096, std 0.01762, σ used 0.0176 -> min 0.6481
  #   normal_consistency mean 0.81877, std 0.004426, σ used 0.0164 (floored) -> min 0.7696
  #   psnr mean 22.579, std 0.1033, σ used 0.452 (floored) -> min 21.22
  #   ssim mean 0.85903, std 0.001833, σ used 0.0172 (floored) -> min 0.8074
  - variant: "NG"
    scene: "csg-object"
    chamfer: {max: 0.01997}
    acc: {max: 0.01175}
    comp: {max: 0.02893}
    f1: {min: 0.6481}
    normal_consistency: {min: 0.7696}
    psnr: {min: 21.22}
    ssim: {min: 0.8074}
  # AG+P on csg-object, seeds 0,1,2:
  #   chamfer mean 0.01841, std 0.0004518, σ used 0.000452 -> max 0.01977
  #   acc mean 0.01134, std 0.0002492, σ used 0.000249 -> max 0.01209
  #   comp mean 0.02548, std 0.001114, σ used 0.00111 -> max 0.02883
  #   f1 mean 0.69471, std 0.01637, σ used 0.0164 -> min 0.6456
  #   normal_consistency mean 0.82619, std 0.00494, σ used 0.0165 (floored) -> min 0.7766
  #   psnr mean 22.597, std 0.07957, σ used 0.452 (floored) -> min 21.24
  #   ssim mean 0.85791, std 0.000738, σ used 0.0172 (floored) -> min 0.8064
  - variant: "AG+P"
    scene: "csg-object"
    chamfer: {max: 0.01977}
    acc: {max: 0.01209}
    comp: {max: 0.02883}
    f1: {min: 0.6456}
    normal_consistency: {min: 0.7766}
    psnr: {min: 21.24}
    ssim: {min: 0.8064}
  # AG on csg-object, seeds 0,1,2:
  #   chamfer mean 0.017768, std 0.0004999, σ used 0.0005 -> max 0.01927
  #   acc mean 0.011107, std 0.0001839, σ used 0.000222 (floored) -> max 0.01178
  #   comp mean 0.024429, std 0.001181, σ used 0.00118 -> max 0.02798
  #   f1 mean 0.70583, std 0.005698, σ used 0.0141 (floored) -> min 0.6634
  #   normal_consistency mean 0.83285, std 0.008869, σ used 0.0167 (floored) -> min 0.7828
  #   psnr mean 22.597, std 0.06138, σ used 0.452 (floored) -> min 21.24
  #   ssim mean 0.85764, std 0.0006003, σ used 0.0172 (floored) -> min 0.8061
  - variant: "AG"
    scene: "csg-object"
    chamfer: {max: 0.01927}
    acc: {max: 0.01178}
    comp: {max: 0.02798}
    f1: {min: 0.6634}
    normal_consistency: {min: 0.7828}
    psnr: {min: 21.24}
    ssim: {min: 0.8061}
  # NG+P-curv on csg-object, seeds 0,1,2:
  #   chamfer mean 0.017845, std 0.0004598, σ used 0.00046 -> max 0.01923
  #   acc mean 0.011314, std 0.0006195, σ used 0.000619 -> max 0.01318
  #   comp mean 0.024375, std 0.0006813, σ used 0.000681 -> max 0.02642
  #   f1 mean 0.71194, std 0.01499, σ used 0.015 -> min 0.6669
  #   normal_consistency mean 0.83808, std 0.007298, σ used 0.0168 (floored) -> min 0.7877
  #   psnr mean 22.762, std 0.08181, σ used 0.455 (floored) -> min 21.39
  #   ssim mean 0.86131, std 0.001194, σ used 0.0172 (floored) -> min 0.8096
  - variant: "NG+P-curv"
    scene: "csg-object"
    chamfer: {max: 0.01923}
    acc: {max: 0.01318}
    comp: {max: 0.02642}
    f1: {min: 0.6669}
    normal_consistency: {min: 0.7877}
    psnr: {min: 21.39}
    ssim: {min: 0.8096}
  # NG+P-warmup on csg-object, seeds 0,1,2:
  #   chamfer mean 0.01877, std 0.0001671, σ used 0.000375 (floored) -> max 0.0199
  #   acc mean 0.0108, std 0.0003352, σ used 0.000335 -> max 0.01181
  #   comp mean 0.026741, std 0.000429, σ used 0.000535 (floored) -> max 0.02835
  #   f1 mean 0.70121, std 0.008452, σ used 0.014 (floored) -> min 0.6591
  #   normal_consistency mean 0.81881, std 0.0009273, σ used 0.0164 (floored) -> min 0.7696
  #   psnr mean 22.568, std 0.08065, σ used 0.451 (floored) -> min 21.21
  #   ssim mean 0.8603, std 0.001804, σ used 0.0172 (floored) -> min 0.8086
  - variant: "NG+P-warmup"
    scene: "csg-object"
    chamfer: {max: 0.0199}
    acc: {max: 0.01181}
    comp: {max: 0.02835}
    f1: {min: 0.6591}
    normal_consistency: {min: 0.7696}
    psnr: {min: 21.21}
    ssim: {min: 0.8086}
  # NG+P on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.031637, std 0.0016, σ used 0.0016 -> max 0.03644
  #   acc mean 0.028043, std 0.001859, σ used 0.00186 -> max 0.03362
  #   comp mean 0.03523, std 0.001441, σ used 0.00144 -> max 0.03956
  #   f1 mean 0.4714, std 0.02359, σ used 0.0236 -> min 0.4006
  #   normal_consistency mean 0.71369, std 0.02117, σ used 0.0212 -> min 0.6501
  #   psnr mean 17.732, std 0.1507, σ used 0.355 (floored) -> min 16.66
  #   ssim mean 0.63931, std 0.008616, σ used 0.0128 (floored) -> min 0.6009
  - variant: "NG+P"
    scene: "thin-rods"
    chamfer: {max: 0.03644}
    acc: {max: 0.03362}
    comp: {max: 0.03956}
    f1: {min: 0.4006}
    normal_consistency: {min: 0.6501}
    psnr: {min: 16.66}
    ssim: {min: 0.6009}
  # NG on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.032055, std 0.001763, σ used 0.00176 -> max 0.03735
  #   acc mean 0.027807, std 0.002607, σ used 0.00261 -> max 0.03563
  #   comp mean 0.036302, std 0.0009582, σ used 0.000958 -> max 0.03918
  #   f1 mean 0.464, std 0.03914, σ used 0.0391 -> min 0.3465
  #   normal_consistency mean 0.71074, std 0.03621, σ used 0.0362 -> min 0.602
  #   psnr mean 17.655, std 0.1357, σ used 0.353 (floored) -> min 16.59
  #   ssim mean 0.63445, std 0.007856, σ used 0.0127 (floored) -> min 0.5963
  - variant: "NG"
    scene: "thin-rods"
    chamfer: {max: 0.03735}
    acc: {max: 0.03563}
    comp: {max: 0.03918}
    f1: {min: 0.3465}
    normal_consistency: {min: 0.602}
    psnr: {min: 16.59}
    ssim: {min: 0.5963}
  # AG+P on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.028797, std 0.002884, σ used 0.00288 -> max 0.03745
  #   acc mean 0.026162, std 0.003777, σ used 0.00378 -> max 0.0375
  #   comp mean 0.031432, std 0.001997, σ used 0.002 -> max 0.03743
  #   f1 mean 0.4648, std 0.01873, σ used 0.0187 -> min 0.4086
  #   normal_consistency mean 0.74703, std 0.03202, σ used 0.032 -> min 0.6509
  #   psnr mean 17.961, std 0.1376, σ used 0.359 (floored) -> min 16.88
  #   ssim mean 0.64973, std 0.007813, σ used 0.013 (floored) -> min 0.6107
  - variant: "AG+P"
    scene: "thin-rods"
    chamfer: {max: 0.03745}
    acc: {max: 0.0375}
    comp: {max: 0.03743}
    f1: {min: 0.4086}
    normal_consistency: {min: 0.6509}
    psnr: {min: 16.88}
    ssim: {min: 0.6107}
  # AG on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.028571, std 0.002713, σ used 0.00271 -> max 0.03672
  #   acc mean 0.025424, std 0.004674, σ used 0.00467 -> max 0.03945
  #   comp mean 0.031717, std 0.0007637, σ used 0.000764 -> max 0.03401
  #   f1 mean 0.44708, std 0.003035, σ used 0.00894 (floored) -> min 0.4202
  #   normal_consistency mean 0.76181, std 0.03129, σ used 0.0313 -> min 0.6679
  #   psnr mean 18.068, std 0.2517, σ used 0.361 (floored) -> min 16.98
  #   ssim mean 0.65391, std 0.01183, σ used 0.0131 (floored) -> min 0.6146
  - variant: "AG"
    scene: "thin-rods"
    chamfer: {max: 0.03672}
    acc: {max: 0.03945}
    comp: {max: 0.03401}
    f1: {min: 0.4202}
    normal_consistency: {min: 0.6679}
    psnr: {min: 16.98}
    ssim: {min: 0.6146}
  # NG+P-curv on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.029037, std 0.001756, σ used 0.00176 -> max 0.03431
  #   acc mean 0.026487, std 0.001976, σ used 0.00198 -> max 0.03242
  #   comp mean 0.031586, std 0.001542, σ used 0.00154 -> max 0.03622
  #   f1 mean 0.45664, std 0.0364, σ used 0.0364 -> min 0.3474
  #   normal_consistency mean 0.74744, std 0.01739, σ used 0.0174 -> min 0.6952
  #   psnr mean 18.025, std 0.1517, σ used 0.36 (floored) -> min 16.94
  #   ssim mean 0.65252, std 0.007865, σ used 0.0131 (floored) -> min 0.6133
  - variant: "NG+P-curv"
    scene: "thin-rods"
    chamfer: {max: 0.03431}
    acc: {max: 0.03242}
    comp: {max: 0.03622}
    f1: {min: 0.3474}
    normal_consistency: {min: 0.6952}
    psnr: {min: 16.94}
    ssim: {min: 0.6133}
  # NG+P-warmup on thin-rods, seeds 0,1,2:
  #   chamfer mean 0.028964, std 0.006353, σ used 0.00635 -> max 0.04803
  #   acc mean 0.023362, std 0.009169, σ used 0.00917 -> max 0.05087
  #   comp mean 0.034566, std 0.00362, σ used 0.00362 -> max 0.04543
  #   f1 mean 0.54466, std 0.06683, σ used 0.0668 -> min 0.3441
  #   normal_consistency mean 0.73766, std 0.07675, σ used 0.0768 -> min 0.5073
  #   psnr mean 17.736, std 0.2588, σ used 0.355 (floored) -> min 16.67
  #   ssim mean 0.64108, std 0.01815, σ used 0.0182 -> min 0.5866
  - variant: "NG+P-warmup"
    scene: "thin-rods"
    chamfer: {max: 0.04803}
    acc: {max: 0.05087}
    comp: {max: 0.04543}
    f1: {min: 0.3441}
    normal_consistency: {min: 0.5073}
    psnr: {min: 16.67}
    ssim: {min: 0.5866}
  # NG+P on bowl, seeds 0,1,2:
  #   chamfer mean 0.030797, std 3.542e-05, σ used 0.000616 (floored) -> max 0.03265
  #   acc mean 0.023623, std 0.0001244, σ used 0.000472 (floored) -> max 0.02504
  #   comp mean 0.037971, std 6.2e-05, σ used 0.000759 (floored) -> max 0.04025
  #   f1 mean 0.62839, std 0.0009551, σ used 0.0126 (floored) -> min 0.5906
  #   normal_consistency mean 0.8361, std 0.000926, σ used 0.0167 (floored) -> min 0.7859
  #   psnr mean 25.033, std 0.07794, σ used 0.501 (floored) -> min 23.53
  #   ssim mean 0.85627, std 0.0009626, σ used 0.0171 (floored) -> min 0.8048
  - variant: "NG+P"
    scene: "bowl"
    chamfer: {max: 0.03265}
    acc: {max: 0.02504}
    comp: {max: 0.04025}
    f1: {min: 0.5906}
    normal_consistency: {min: 0.7859}
    psnr: {min: 23.53}
    ssim: {min: 0.8048}
  # NG on bowl, seeds 0,1,2:
  #   chamfer mean 0.030883, std 0.0002926, σ used 0.000618 (floored) -> max 0.03274
  #   acc mean 0.024102, std 0.0004881, σ used 0.000488 -> max 0.02557
  #   comp mean 0.037664, std 0.000104, σ used 0.000753 (floored) -> max 0.03993
  #   f1 mean 0.62741, std 0.002703, σ used 0.0125 (floored) -> min 0.5897
  #   normal_consistency mean 0.83507, std 0.001258, σ used 0.0167 (floored) -> min 0.7849
  #   psnr mean 24.72, std 0.04276, σ used 0.494 (floored) -> min 23.23
  #   ssim mean 0.85263, std 0.001338, σ used 0.0171 (floored) -> min 0.8014
  - variant: "NG"
    scene: "bowl"
    chamfer: {max: 0.03274}
    acc: {max: 0.02557}
    comp: {max: 0.03993}
    f1: {min: 0.5897}
    normal_consistency: {min: 0.7849}
    psnr: {min: 23.23}
    ssim: {min: 0.8014}
  # AG+P on bowl, seeds 0,1,2:
  #   chamfer mean 0.031393, std 0.0002762, σ used 0.000628 (floored) -> max 0.03328
  #   acc mean 0.025303, std 0.0003988, σ used 0.000506 (floored) -> max 0.02683
  #   comp mean 0.037483, std 0.0001862, σ used 0.00075 (floored) -> max 0.03974
  #   f1 mean 0.61696, std 0.004025, σ used 0.0123 (floored) -> min 0.5799
  #   normal_consistency mean 0.83364, std 0.001769, σ used 0.0167 (floored) -> min 0.7836
  #   psnr mean 24.631, std 0.1171, σ used 0.493 (floored) -> min 23.15
  #   ssim mean 0.84858, std 0.002771, σ used 0.017 (floored) -> min 0.7976
  - variant: "AG+P"
    scene: "bowl"
    chamfer: {max: 0.03328}
    acc: {max: 0.02683}
    comp: {max: 0.03974}
    f1: {min: 0.5799}
    normal_consistency: {min: 0.7836}
    psnr: {min: 23.15}
    ssim: {min: 0.7976}
  # AG on bowl, seeds 0,1,2:
  #   chamfer mean 0.031392, std 0.0001199, σ used 0.000628 (floored) -> max 0.03328
  #   acc mean 0.025049, std 0.0003118, σ used 0.000501 (floored) -> max 0.02656
  #   comp mean 0.037735, std 0.0002191, σ used 0.000755 (floored) -> max 0.04
  #   f1 mean 0.61885, std 0.001815, σ used 0.0124 (floored) -> min 0.5817
  #   normal_consistency mean 0.83579, std 0.001985, σ used 0.0167 (floored) -> min 0.7856
  #   psnr mean 24.633, std 0.2004, σ used 0.493 (floored) -> min 23.15
  #   ssim mean 0.84927, std 0.003617, σ used 0.017 (floored) -> min 0.7983
  - variant: "AG"
    scene: "bowl"
    chamfer: {max: 0.03328}
    acc: {max: 0.02656}
    comp: {max: 0.04}
    f1: {min: 0.5817}
    normal_consistency: {min: 0.7856}
    psnr: {min: 23.15}
    ssim: {min: 0.7983}
  # NG+P-curv on bowl, seeds 0,1,2:
  #   chamfer mean 0.031422, std 0.0002783, σ used 0.000628 (floored) -> max 0.03331
  #   acc mean 0.025417, std 0.0003621, σ used 0.000508 (floored) -> max 0.02695
  #   comp mean 0.037427, std 0.0002002, σ used 0.000749 (floored) -> max 0.03968
  #   f1 mean 0.6133, std 0.007268, σ used 0.0123 (floored) -> min 0.5765
  #   normal_consistency mean 0.8334, std 0.002841, σ used 0.0167 (floored) -> min 0.7833
  #   psnr mean 24.655, std 0.1607, σ used 0.493 (floored) -> min 23.17
  #   ssim mean 0.85, std 0.002682, σ used 0.017 (floored) -> min 0.799
  - variant: "NG+P-curv"
    scene: "bowl"
    chamfer: {max: 0.03331}
    acc: {max: 0.02695}
    comp: {max: 0.03968}
    f1: {min: 0.5765}
    normal_consistency: {min: 0.7833}
    psnr: {min: 23.17}
    ssim: {min: 0.799}
  # NG+P-warmup on bowl, seeds 0,1,2:
  #   chamfer mean 0.030841, std 0.0001617, σ used 0.000617 (floored) -> max 0.0327
  #   acc mean 0.023834, std 8.904e-05, σ used 0.000477 (floored) -> max 0.02527
  #   comp mean 0.037848, std 0.0003747, σ used 0.000757 (floored) -> max 0.04012
  #   f1 mean 0.62779, std 0.001176, σ used 0.0126 (floored) -> min 0.5901
  #   normal_consistency mean 0.83528, std 0.001252, σ used 0.0167 (floored) -> min 0.7851
  #   psnr mean 24.76, std 0.08209, σ used 0.495 (floored) -> min 23.27
  #   ssim mean 0.85321, std 0.001662, σ used 0.0171 (floored) -> min 0.802
  - variant: "NG+P-warmup"
    scene: "bowl"
    chamfer: {max: 0.0327}
    acc: {max: 0.02527}
    comp: {max: 0.04012}
    f1: {min: 0.5901}
    normal_consistency: {min: 0.7851}
    psnr: {min: 23.27}
    ssim: {min: 0.802}
  # NG+P on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.050442, std 0.002077, σ used 0.00208 -> max 0.05668
  #   acc mean 0.051196, std 0.002712, σ used 0.00271 -> max 0.05934
  #   comp mean 0.049688, std 0.00197, σ used 0.00197 -> max 0.0556
  #   f1 mean 0.17543, std 0.01396, σ used 0.014 -> min 0.1335
  #   normal_consistency mean 0.66854, std 0.01378, σ used 0.0138 -> min 0.6271
  #   psnr mean 29.563, std 0.2768, σ used 0.591 (floored) -> min 27.78
  #   ssim mean 0.92449, std 0.002579, σ used 0.0185 (floored) -> min 0.869
  - variant: "NG+P"
    scene: "textureless-planes"
    chamfer: {max: 0.05668}
    acc: {max: 0.05934}
    comp: {max: 0.0556}
    f1: {min: 0.1335}
    normal_consistency: {min: 0.6271}
    psnr: {min: 27.78}
    ssim: {min: 0.869}
  # NG on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.050988, std 0.001487, σ used 0.00149 -> max 0.05545
  #   acc mean 0.051301, std 0.001735, σ used 0.00173 -> max 0.05651
  #   comp mean 0.050676, std 0.002447, σ used 0.00245 -> max 0.05802
  #   f1 mean 0.17467, std 0.01798, σ used 0.018 -> min 0.1207
  #   normal_consistency mean 0.65416, std 0.02496, σ used 0.025 -> min 0.5792
  #   psnr mean 29.373, std 0.6084, σ used 0.608 -> min 27.54
  #   ssim mean 0.9224, std 0.0083, σ used 0.0184 (floored) -> min 0.867
  - variant: "NG"
    scene: "textureless-planes"
    chamfer: {max: 0.05545}
    acc: {max: 0.05651}
    comp: {max: 0.05802}
    f1: {min: 0.1207}
    normal_consistency: {min: 0.5792}
    psnr: {min: 27.54}
    ssim: {min: 0.867}
  # AG+P on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.049659, std 0.0004593, σ used 0.000993 (floored) -> max 0.05264
  #   acc mean 0.051216, std 0.001207, σ used 0.00121 -> max 0.05484
  #   comp mean 0.048103, std 0.000295, σ used 0.000962 (floored) -> max 0.05099
  #   f1 mean 0.19679, std 0.004832, σ used 0.00483 -> min 0.1822
  #   normal_consistency mean 0.6599, std 0.01331, σ used 0.0133 -> min 0.6199
  #   psnr mean 29.676, std 0.3765, σ used 0.594 (floored) -> min 27.89
  #   ssim mean 0.92369, std 0.004135, σ used 0.0185 (floored) -> min 0.8682
  - variant: "AG+P"
    scene: "textureless-planes"
    chamfer: {max: 0.05264}
    acc: {max: 0.05484}
    comp: {max: 0.05099}
    f1: {min: 0.1822}
    normal_consistency: {min: 0.6199}
    psnr: {min: 27.89}
    ssim: {min: 0.8682}
  # AG on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.050076, std 0.0004506, σ used 0.001 (floored) -> max 0.05309
  #   acc mean 0.051811, std 0.00102, σ used 0.00104 (floored) -> max 0.05493
  #   comp mean 0.04834, std 0.0004254, σ used 0.000967 (floored) -> max 0.05125
  #   f1 mean 0.19797, std 0.004722, σ used 0.00472 -> min 0.1838
  #   normal_consistency mean 0.65552, std 0.003979, σ used 0.0131 (floored) -> min 0.6161
  #   psnr mean 29.558, std 0.4281, σ used 0.591 (floored) -> min 27.78
  #   ssim mean 0.92243, std 0.004872, σ used 0.0184 (floored) -> min 0.867
  - variant: "AG"
    scene: "textureless-planes"
    chamfer: {max: 0.05309}
    acc: {max: 0.05493}
    comp: {max: 0.05125}
    f1: {min: 0.1838}
    normal_consistency: {min: 0.6161}
    psnr: {min: 27.78}
    ssim: {min: 0.867}
  # NG+P-curv on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.049148, std 0.001464, σ used 0.00146 -> max 0.05355
  #   acc mean 0.051208, std 0.002056, σ used 0.00206 -> max 0.05738
  #   comp mean 0.047089, std 0.001068, σ used 0.00107 -> max 0.0503
  #   f1 mean 0.21035, std 0.01766, σ used 0.0177 -> min 0.1573
  #   normal_consistency mean 0.65805, std 0.003699, σ used 0.0132 (floored) -> min 0.6185
  #   psnr mean 30.022, std 0.3085, σ used 0.6 (floored) -> min 28.22
  #   ssim mean 0.92838, std 0.00245, σ used 0.0186 (floored) -> min 0.8726
  - variant: "NG+P-curv"
    scene: "textureless-planes"
    chamfer: {max: 0.05355}
    acc: {max: 0.05738}
    comp: {max: 0.0503}
    f1: {min: 0.1573}
    normal_consistency: {min: 0.6185}
    psnr: {min: 28.22}
    ssim: {min: 0.8726}
  # NG+P-warmup on textureless-planes, seeds 0,1,2:
  #   chamfer mean 0.050809, std 0.001542, σ used 0.00154 -> max 0.05544
  #   acc mean 0.050782, std 0.00202, σ used 0.00202 -> max 0.05685
  #   comp mean 0.050836, std 0.001849, σ used 0.00185 -> max 0.05639
  #   f1 mean 0.18491, std 0.019, σ used 0.019 -> min 0.1279
  #   normal_consistency mean 0.65495, std 0.02209, σ used 0.0221 -> min 0.5886
  #   psnr mean 29.444, std 0.5066, σ used 0.589 (floored) -> min 27.67
  #   ssim mean 0.9228, std 0.005993, σ used 0.0185 (floored) -> min 0.8674
  - variant: "NG+P-warmup"
    scene: "textureless-planes"
    chamfer: {max: 0.05544}
    acc: {max: 0.05685}
    comp: {max: 0.05639}
    f1: {min: 0.1279}
    normal_consistency: {min: 0.5886}
    psnr: {min: 27.67}
    ssim: {min: 0.8674}
