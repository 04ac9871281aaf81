handsplat_area_tests(ops)

# The small cases of each kernel test under Oclgrind (label `oclgrind`; tests/CMakeLists.txt). Left
# out for time: the large and many-size cases (the sort and scan tests at 100k keys, whose kernels
# run in every raster case; tile-height sweeps; SSIM's wide rows; the pose chain, 85 s there), and
# LPIPS's layer kernels, whose smallest device case (a reduced VGG) takes 35 s there; the conv,
# pool and affine layers beneath them are checked in nn_layers.
# The raster cases run in both compositing shapes (gtest parameters /lanes and /pixel); the GPU
# shape's 256-item groups cost Oclgrind more, so it keeps to fewer of them.
handsplat_oclgrind_test(ops.raster_forward
  "*RasterForward.MatchesReferenceWithFiveFeatureChannels/*:*RasterForward.EmptySceneGivesBackground/*:*RasterForward.SingleGaussianAndOnePixelImage/*:*RasterForward.BehindTheCameraAndOffScreenAreCulled/lanes:*RasterForward.OneGaussianCoveringTheWholeImage/lanes:*RasterForward.BadCameraAndOptionsAreRejected/lanes")
handsplat_oclgrind_test(ops.raster_backward
  "*RasterBackward.RgbWithAlphaAndDepthMatchesReference/lanes:*RasterBackward.TinySceneMatchesReference/pixel:*RasterBackward.FiveFeatureChannelsMatchReference/lanes:*RasterBackward.SmallLocalMemoryGetsASmallerBatchAndTheSameGradients/lanes:*RasterBackward.NoShapeFitsTheLocalMemoryNamesKernelNeedAndLimit/*:*RasterBackward.EmptySceneAndCulledGaussiansGetZeroGradients/lanes")
handsplat_oclgrind_test(ops.radix_sort "RadixSortTest.ExtremeKeys:RadixSortTest.RejectsShortBuffers")
handsplat_oclgrind_test(ops.loss_lbs "LossLbs.*")
handsplat_oclgrind_test(ops.loss_mask "LossMask.L1AndL2OnOddSizes:LossMask.EmptyAndFullMasks:LossMask.UnionIsPixelwiseMax")
handsplat_oclgrind_test(ops.image_patch "ImagePatchTest.*")
handsplat_oclgrind_test(ops.loss_reg "LossReg.ColorMatchesReference:LossReg.ScaleMatchesReference:LossReg.EmptyAndMismatched")
handsplat_oclgrind_test(ops.loss_ssim "LossSsim.IdenticalImagesGiveZeroLoss:LossSsim.EmptyMaskIsZeroAndLeavesGradient")
handsplat_oclgrind_test(ops.optim_adam "OptimAdam.*")
# Oclgrind 21.10's uninitialized-value checker segfaults on the 16-lane shuffles conv3x3 builds its
# shifted taps from (at -O0 and -O2 alike); the layers are checked for races, bounds and API use.
handsplat_oclgrind_test(ops.nn_layers "NnLayersTest.ConvTileVariantsAgree:NnLayersTest.ReluBackwardMasksByOutput:NnLayersTest.MaxpoolForwardBackwardMatchReference"
  CHECKS --data-races --check-api)
# The agent kernels build with -cl-opt-disable there: at -O2 LLVM 14 emits `freeze` for their
# divisions, which the uninitialized-value checker does not implement (a fatal error, zero results).
handsplat_oclgrind_test(ops.agent_kernels "AgentKernels.*SmallRagged:AgentKernels.*Rejects*:AgentKernels.HandChainMatchesFiniteDifferences:AgentKernels.HeadsMatchReference:AgentKernels.ExplicitHeadMatchesReference"
  CHECKS --data-races --uninitialized --check-api --build-options -cl-opt-disable)
handsplat_oclgrind_test(ops.agent_model "AgentModel.*"
  CHECKS --data-races --uninitialized --check-api --build-options -cl-opt-disable)
