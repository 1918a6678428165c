// soft_shadows.pov — POV-Ray 3.7 version of scenes/soft_shadows.toml (its area lights as POV-Ray's area_light).
// Render:  povray +Isoft_shadows.pov +W320 +H240 +AM2 +A0.0 +R3 +WT2 -D -GA +FN8 File_Gamma=srgb Declare=AREA_N=17
// Conventions as ../shared/bench/showcase.pov: linear lighting (assumed_gamma 1), the right-handed camera through
// `right -x*aspect`, so coordinates are gpurt's as they stand and the image has gpurt's orientation.
// AREA_N (default 9): POV-Ray's n × n lights per area light, jittered; ADAPTIVE (default none): its `adaptive` level.
// The axes as they stand: scaled by (n-1)/n (if POV-Ray's jittered lights reached half a cell past each end) the
// image parts further from gpurt's (48.7 against 50.0 dB at n = 5), so its lights cover the axes as gpurt's samples do.

#version 3.7;
#ifndef (AREA_N) #declare AREA_N = 9; #end

global_settings { assumed_gamma 1.0 max_trace_level 11 ambient_light rgb <1, 1, 1> }

camera {
  perspective
  location <0, 4, -8>
  up y
  right -x * image_width / image_height
  angle 2 * degrees(atan(tan(radians(22.5)) * image_width / image_height))
  look_at <0, 0.5, 0>
}

background { rgb <0.05, 0.05, 0.1> }

// A 2 × 1.5 panel centred at (-3, 5, -1), turned -20 degrees about z (gpurt's `rotate`, right-handed).
light_source {
  <-3, 5, -1> color rgb <1.0, 0.6, 0.4> * 0.8
  area_light <2 * cos(radians(20)), -2 * sin(radians(20)), 0>, <0, 0, 1.5>, AREA_N, AREA_N
  jitter
  #ifdef (ADAPTIVE) adaptive ADAPTIVE #end
}

// The globe of radius 0.6: POV-Ray's disc facing the lit point (`circular orient`), of the sphere's diameter.
light_source {
  <3.5, 4, -2.5> color rgb <0.4, 0.6, 1.0> * 0.8
  area_light <1.2, 0, 0>, <0, 1.2, 0>, AREA_N, AREA_N
  jitter circular orient
  #ifdef (ADAPTIVE) adaptive ADAPTIVE #end
}

#declare F_Floor = finish { ambient 0.05 diffuse 0.8 brilliance 1 phong 0.1 phong_size 32 specular 0 reflection 0 }
#declare F_White = finish { ambient 0.05 diffuse 0.8 brilliance 1 phong 0.5 phong_size 32 specular 0 reflection 0 }

polygon {
  5, <-10, 0, -10>, <10, 0, -10>, <10, 0, 10>, <-10, 0, 10>, <-10, 0, -10>
  texture { pigment { rgb <0.9, 0.9, 0.9> } finish { F_Floor } }
}
#declare T_White = texture { pigment { rgb <0.95, 0.95, 0.95> } finish { F_White } }
sphere { <-1.2, 1.0, 0.0>, 1.0 texture { T_White } }
sphere { <1.3, 0.6, -0.8>, 0.6 texture { T_White } }
box { <-0.25, 0, -0.25>, <0.25, 1.5, 0.25> texture { T_White } rotate 30 * y translate <0.3, 0, 1.8> }
