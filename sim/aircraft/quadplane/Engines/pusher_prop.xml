<?xml version="1.0"?>
<!-- 12x8 pusher propeller: CT(J) and CP(J) from blade-element momentum theory (derive.py). -->
<propeller name="quadplane 12x8 pusher propeller" version="1.1">
  <ixx unit="KG*M2"> 1.50e-04 </ixx> <!-- blade pair as a slender rod: m L^2 / 12 -->
  <diameter unit="IN"> 12 </diameter>
  <numblades> 2 </numblades>
  <constspeed> 0 </constspeed>
  <table name="C_THRUST" type="internal">
    <tableData>
         0.000   0.07392
         0.050   0.07358
         0.100   0.07303
         0.150   0.07210
         0.200   0.07061
         0.250   0.06843
         0.300   0.06547
         0.350   0.06166
         0.400   0.05700
         0.450   0.05150
         0.500   0.04519
         0.550   0.03864
         0.600   0.03193
         0.650   0.02508
         0.700   0.01809
         0.750   0.01099
         0.800   0.00359
    </tableData>
  </table>
  <table name="C_POWER" type="internal">
    <tableData>
         0.000   0.02454
         0.050   0.02641
         0.100   0.02833
         0.150   0.03017
         0.200   0.03180
         0.250   0.03309
         0.300   0.03389
         0.350   0.03410
         0.400   0.03364
         0.450   0.03243
         0.500   0.03040
         0.550   0.02785
         0.600   0.02477
         0.650   0.02116
         0.700   0.01698
         0.750   0.01222
         0.800   0.00672
    </tableData>
  </table>
</propeller>
