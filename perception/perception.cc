// perception/: image preprocessing, point clouds, encoders.
