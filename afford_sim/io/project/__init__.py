"""afford-sim's own files: descriptors, detections, verdicts, catalogue, saliency sets, models."""
