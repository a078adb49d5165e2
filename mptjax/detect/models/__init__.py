"""The detectors' networks as Flax modules: YOLOX (``yolox``), SSDLite-MobileNetV2
(``ssdlite``), the chapter's Faster R-CNN (``faster_rcnn``) on ResNet-30 (``resnet``), and the
convolution forms they share (``layers``). Models import no importer and no training code."""
