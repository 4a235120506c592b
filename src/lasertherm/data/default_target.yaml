# lasertherm calibration target: triangles in the target frame, metres (docs/extrinsics.md)
name: V 150 deg
temperature_c: 45.0
triangles:
- - [0.0, 0.0, 0.0]
  - [0.12940952255126037, 0.48296291314453416, 0.4]
  - [0.0, 0.0, 0.8]
- - [0.0, -0.0, 0.0]
  - [0.0, 0.0, 0.8]
  - [0.12940952255126037, -0.48296291314453416, 0.4]
