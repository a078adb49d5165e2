"""Foreign weight files read into the models' variables: ONNX (``onnx_graph``) and TensorFlow
GraphDef (``graphdef``) readers over a minimal protobuf decoder (``protobuf``), PyTorch
checkpoints (``torch_checkpoint``), and the importers that map them onto a model by the
graph's structure (``conv_graph``): ``yolox`` and ``ssdlite``."""
