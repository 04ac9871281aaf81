# `handsplat selftest`: the kernels against their references on the user's device.
handsplat_area_library(selftest DEPS handsplat_ops handsplat_ref fmt::fmt)
