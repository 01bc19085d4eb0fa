<?xml version="1.0"?>
<!-- 15x5 lift propeller: CT(J) and CP(J) from blade-element momentum theory (derive.py). -->
<propeller name="quadplane 15x5 lift propeller" version="1.1">
  <ixx unit="KG*M2"> 3.00e-04 </ixx> <!-- blade pair as a slender rod: m L^2 / 12 -->
  <diameter unit="IN"> 15 </diameter>
  <numblades> 2 </numblades>
  <constspeed> 0 </constspeed>
  <table name="C_THRUST" type="internal">
    <tableData>
         0.000   0.05219
         0.050   0.04877
         0.100   0.04480
         0.150   0.04025
         0.200   0.03512
         0.250   0.02956
         0.300   0.02361
         0.350   0.01731
         0.400   0.01067
         0.450   0.00331
    </tableData>
  </table>
  <table name="C_POWER" type="internal">
    <tableData>
         0.000   0.01489
         0.050   0.01504
         0.100   0.01501
         0.150   0.01473
         0.200   0.01414
         0.250   0.01321
         0.300   0.01190
         0.350   0.01014
         0.400   0.00788
         0.450   0.00488
    </tableData>
  </table>
</propeller>
