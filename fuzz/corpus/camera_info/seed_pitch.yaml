image_width: 160
image_height: 120
camera_matrix: {rows: 3, cols: 3, data: [131.25, 0, 79.5, 0, 131.25, 59.5, 0, 0, 1]}
distortion_model: rational_polynomial
distortion_coefficients: {rows: 1, cols: 8, data: [0.1, 0, 0, 0, 0, 0, 0, 0]}
pitch_deg: 12.5
