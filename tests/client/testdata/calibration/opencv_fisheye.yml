%YAML:1.0
---
image_width: 320
image_height: 240
distortion_model: equidistant
length_unit: m
K1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 300., 0., 160., 0., 300., 120., 0., 0., 1. ]
D1: !!opencv-matrix
   rows: 1
   cols: 4
   dt: d
   data: [ 0.04, -0.012, 0.003, -0.0008 ]
K2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 302., 0., 158., 0., 302., 121., 0., 0., 1. ]
D2: !!opencv-matrix
   rows: 1
   cols: 4
   dt: d
   data: [ 0.035, -0.01, 0.002, -0.0005 ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -0.1, 0., 0. ]
