# The LPIPS-VGG network's description and weights as plain data (no OpenCL, no Eigen): io reads them,
# ops runs them, ref checks them.
handsplat_area_library(vgg)
